"""The children of `swarm up`: started, watched, restarted and stopped.

`Fleet` holds the child processes of one run (each with its log in the run folder; their pids
in children.json); `Supervisor` applies sim/supervise.py's policy to the children that die on
their own and measures the telemetry gap of each restart.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from sim.monitor import RunMonitor
from sim.report import Reporter
from sim.supervise import Action, Restart, SupervisionPolicy, TelemetryGap
from sim.zygote import Forked, Zygote, die_with_parent, enabled

STOP_GRACE_S = 5.0


@dataclass
class Child:
    name: str
    process: subprocess.Popen[bytes] | Forked
    log: IO[bytes]
    module: str = ""
    args: tuple[str, ...] = ()
    restarts: int = 0


class Fleet:
    """The child processes of one run, started in order and stopped in reverse."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.children: list[Child] = []
        self.killed: set[str] = set()
        self.given_up: set[str] = set()  # dead children already dealt with (agents lost)
        self.zygote: Zygote | None = None
        self._zygote_log: IO[bytes] | None = None

    def preload(self, modules: Sequence[str]) -> None:
        """Start the fork server (sim/zygote.py) with these modules: the children started
        after this are forked from it, their imports done once. Off with ZENSWARM_ZYGOTE=0;
        if it fails to start, the children are started by exec, as without it."""
        if not enabled() or self.zygote is not None:
            return
        self._zygote_log = open(self.run_dir / "zygote.log", "wb")  # noqa: SIM115 - in stop()
        self.zygote = Zygote(modules, self._zygote_log)

    def _spawn(
        self, name: str, module: str, args: Sequence[str], log: IO[bytes]
    ) -> subprocess.Popen[bytes] | Forked:
        env = os.environ | {"PYTHONUNBUFFERED": "1"}
        if self.zygote is not None and self.zygote.wait_ready():
            try:
                return self.zygote.spawn(module, args, str(self.run_dir / f"{name}.log"), env)
            except OSError as err:
                log.write(f"--- swarm up: {err}; started by exec ---\n".encode())
                log.flush()
        return subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            preexec_fn=die_with_parent,
            env=env,
        )

    def start(self, name: str, module: str, args: list[str]) -> Child:
        # appended to: a forked child opens the same file in append mode
        log = open(self.run_dir / f"{name}.log", "ab")  # noqa: SIM115 - closed in stop()
        child = Child(name, self._spawn(name, module, args, log), log, module, tuple(args))
        self.children.append(child)
        self._write_pids()
        return child

    def restart(self, child: Child, why: str) -> None:
        """Start `child` again with the same module and arguments, its log continued."""
        child.process.wait()
        child.log.write(f"\n--- swarm up: {why} ---\n".encode())
        child.log.flush()
        child.process = self._spawn(child.name, child.module, child.args, child.log)
        child.restarts += 1
        self._write_pids()

    def _write_pids(self) -> None:
        pids = {c.name: c.process.pid for c in self.children}
        (self.run_dir / "children.json").write_text(json.dumps(pids))

    def dead(self) -> list[Child]:
        """Children that exited without being killed on purpose (an agent_killed fault) and
        are not dealt with yet."""
        return [
            c
            for c in self.children
            if c.process.poll() is not None
            and c.name not in self.killed
            and c.name not in self.given_up
        ]

    def kill(self, name: str) -> bool:
        """kill -9 a child (fault injection); True if it was running."""
        for child in self.children:
            if child.name == name and child.process.poll() is None:
                self.killed.add(name)
                child.process.kill()
                return True
        return False

    def stop(self) -> None:
        """SIGTERM every child but the router, then the router; SIGKILL what outlives its grace."""
        others = [c for c in self.children if c.name != "router"]
        routers = [c for c in self.children if c.name == "router"]
        for group in (others, routers):
            for child in group:
                if child.process.poll() is None:
                    child.process.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + STOP_GRACE_S
            for child in group:
                _wait(child.process, deadline)
                if child.process.poll() is None:
                    child.process.kill()
                    child.process.wait()
                child.log.close()
            if group is others and self.zygote is not None:  # no child is forked any more
                self.zygote.close()
                self.zygote = None
        if self._zygote_log is not None:
            self._zygote_log.close()
            zygote_log = Path(self._zygote_log.name)
            if zygote_log.exists() and zygote_log.stat().st_size == 0:
                zygote_log.unlink()  # a run folder shows it only when it says something


def _wait(process: subprocess.Popen[bytes] | Forked, deadline: float) -> None:
    try:
        process.wait(timeout=max(0.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        pass


def wait_for_port(port: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


class Supervisor:
    """Deals with children that die on their own (sim/supervise.py's policy): restarts,
    lost agents, or the reason the run ends; measures the telemetry gap of each restart."""

    def __init__(self, fleet: Fleet, reporter: Reporter, monitor: RunMonitor, port: int) -> None:
        self.fleet, self.reporter, self.monitor, self.port = fleet, reporter, monitor, port
        self.policy = SupervisionPolicy()
        self.gap = TelemetryGap()
        self.started = time.monotonic()
        self.restarts: list[Restart] = []
        self.lost_agents: list[str] = []

    def on_state(self) -> None:
        for restart in self.gap.on_state(time.monotonic() - self.started):
            self._say(
                f"telemetry resumed after {restart.name}'s restart: a gap of "
                f"{restart.telemetry_gap_s:.2f} s"
            )

    def check(self) -> str | None:
        """Handle every child that died; the reason the run must end, or None."""
        for child in self.fleet.dead():
            decision = self.policy.decide(child.name, child.process.poll(), child.restarts)
            self._say(decision.reason)
            if decision.action is Action.END:
                self.reporter.fail(f"{decision.reason}; see {self.fleet.run_dir}/{child.name}.log")
                return f"{child.name} exited"
            if decision.action is Action.CARRY_ON:
                self.fleet.given_up.add(child.name)
                self.lost_agents.append(child.name)
                continue
            restart = Restart(
                child.name,
                decision.reason,
                time.monotonic() - self.started,
                self.monitor.sim_time_s,
            )
            self.restarts.append(restart)
            self.gap.on_death(restart)
            self.fleet.restart(child, decision.reason)
            if child.name == "router" and not wait_for_port(self.port, 10.0):
                self.reporter.fail(f"the router did not come back on port {self.port}")
                return "router exited"
        return None

    def _say(self, line: str) -> None:
        stamped = f"{self.monitor.sim_time_s:6.2f} s  supervisor: {line}"
        self.monitor.events.append(stamped)
        if self.reporter.quiet:  # the live view prints events; say restarts even when quiet
            self.reporter.console.print(stamped, markup=False, highlight=False)

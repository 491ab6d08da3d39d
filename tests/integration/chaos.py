"""A chaos run (issue 11): `swarm up` in lockstep on a generated scenario (chaos_scenario.py)
whose faults the sim and the launcher inject at their sim times, while this test listens to
the swarm (Truth and the vehicles' states, as `swarm status` would) and SIGKILLs central at
the plan's sim times; `swarm up` restarts it from its journal. Then chaos_judge.py checks the
invariants at every event. Bounded in wall time: the launcher's own limit, and ours above it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from central.journal import JOURNAL_NAME, Journal
from messages.keys import Keys
from messages.sim import Truth
from messages.transport import Shell, open_session
from messages.vehicle import VehicleState
from tests.integration.central_faults import child_pid, run_dir_of, stop, wait_for
from tests.integration.chaos_judge import Live, Verdict, judge, parked_on
from tests.integration.chaos_scenario import ChaosPlan
from tests.integration.conftest import ROOT

NS = 1e9


@dataclass
class ChaosRun:
    plan: ChaosPlan
    code: int | None
    stdout: str
    summary: dict[str, Any]
    live: Live
    verdict: Verdict
    wall_s: float
    run_dir: Path
    parked: dict[str, int]  # lost targets with another vehicle stopped on them (bug B's sign)

    def check_lost(self) -> None:
        """Every target done or reported failed (a vehicle parked on a lost one is named)."""
        assert self.verdict.lost == [], (
            f"targets neither done nor reported failed: {self.verdict.lost} "
            f"(another vehicle parked on: {self.parked})"
        )

    def figures(self) -> str:
        """One line of the run's figures, for the campaign's print."""
        happened = len(self.verdict.windows)
        return (
            f"seed {self.plan.seed}: {self.summary.get('outcome')}, {happened}/"
            f"{len(self.plan.events_s)} events, kills {len(self.live.kills)} at "
            f"{[round(t, 2) for t, _ in self.live.kills]} s (settled again at "
            f"{[round(t, 2) for t in self.live.settled_s]} s), parked on lost {self.parked}, "
            f"targets {len(self.summary['targets'])}: {self.verdict.line()}, "
            f"sim time {self.summary['sim_time_s']:.1f} s, wall time {self.wall_s:.0f} s"
        )


def _listen(
    shell: Shell, live: Live, events_s: list[float], seen_tick: list[int]
) -> None:
    """Take what arrived: sim time and the sim's counts at each event's tick, and each
    vehicle's claims of visited targets."""
    for item in shell.drain(first_timeout_s=0.1):
        message = item.message
        if isinstance(message, Truth) and message.tick > seen_tick[0]:
            seen_tick[0] = message.tick
            live.sim_time_s = message.sim_time_ns / NS
            live.vehicle_contacts = message.vehicle_contact_count
            live.collisions = message.collisions
            while events_s and live.sim_time_s >= events_s[0]:
                live.snapshots[events_s.pop(0)] = {
                    "sim_time_s": live.sim_time_s,
                    "vehicle_contacts": message.vehicle_contact_count,
                    "collisions": message.collisions,
                }
        elif isinstance(message, VehicleState):
            for target in message.visited_ids:
                claims = live.claims.setdefault(target, {})
                claims.setdefault(message.vehicle_id, message.header.stamp_ns / NS)


def _central_log(run_dir: Path) -> str:
    return (run_dir / "central.log").read_text(errors="replace")


def _kill_central(launcher: int, live: Live, run_dir: Path) -> bool:
    """SIGKILL the running central, once it has taken up the mission again after the last
    kill (restored from its journal and settled): each kill then tests a restart."""
    pid = child_pid(launcher, "central")
    if pid is None or any(pid == killed for _, killed in live.kills):
        return False
    if live.kills and _central_log(run_dir).count("settled after the restart") < len(live.kills):
        return False
    os.kill(pid, signal.SIGKILL)
    live.kills.append((live.sim_time_s, pid))
    return True


def _journal(run_dir: Path) -> tuple[dict[int, list[str]], set[str]]:
    """Central's final journal: each vehicle's plan, and the targets it holds as reached."""
    path = run_dir / JOURNAL_NAME
    if not path.exists():
        return {}, set()
    journal = Journal(path)
    try:
        snapshot = journal.load()
    finally:
        journal.close()
    if snapshot is None:
        return {}, set()
    plans = {v.vehicle_id: list(v.plan) for v in snapshot.vehicles}
    return plans, {t.target_id for t in snapshot.targets if t.status == "reached"}


def run_chaos(plan: ChaosPlan, runs: Path, wall_timeout_s: float) -> ChaosRun:
    """Run the plan to its end (success, its time limit, or wall_timeout_s of wall time)."""
    runs.mkdir(parents=True, exist_ok=True)
    scenario = runs / f"chaos-{plan.seed}.toml"
    scenario.write_text(plan.text)
    started = time.monotonic()
    out = runs / "up.out"  # a file, not a pipe: nobody reads it while the run goes on
    with out.open("w") as sink:
        launcher = subprocess.Popen(
            [sys.executable, "-m", "central.cli", "up", str(scenario), "--quiet", "--runs-dir",
             str(runs), "--wall-timeout-s", str(wall_timeout_s)],
            cwd=ROOT, stdout=sink, stderr=subprocess.STDOUT, text=True, start_new_session=True,
        )
    live = Live()
    try:
        run_dir = wait_for(
            lambda: (d := run_dir_of(runs)) and (d / "connection.json").exists() and d, 120
        )
        assert run_dir is not None, "swarm up made no run folder"
        connection = json.loads((run_dir / "connection.json").read_text())
        with open_session([connection["endpoint"]]) as session:
            keys = Keys(connection["fleet"])
            shell = Shell(session, keys, "operator", f"chaos{os.getpid()}")
            shell.subscribe(keys.truth, Truth)
            shell.subscribe(keys.state_all, VehicleState)
            events, kills, tick = list(plan.events_s), list(plan.kill_central_at_s), [-1]
            deadline = started + wall_timeout_s + 120  # the launcher's own limit comes first
            while launcher.poll() is None and time.monotonic() < deadline:
                _listen(shell, live, events, tick)
                if kills and live.sim_time_s >= kills[0]:
                    if _kill_central(launcher.pid, live, run_dir):
                        kills.pop(0)
                if len(live.settled_s) < len(live.kills) and "settled after the restart" in (
                    _central_log(run_dir)[-4000:]
                ):
                    live.settled_s.append(live.sim_time_s)
            shell.close()
    finally:
        stop(launcher)
    wall_s = time.monotonic() - started
    stdout = out.read_text(errors="replace")
    summary = json.loads((run_dir / "summary.json").read_text())
    central_log = _central_log(run_dir)
    fault_events = [(at_s, f"{kind} on {vehicle}") for at_s, kind, vehicle in plan.faults]
    kill_events = [(t, "central killed") for t in plan.kill_central_at_s]
    (run_dir / "chaos-live.json").write_text(json.dumps(dataclasses.asdict(live)))  # to re-judge
    plans, reached = _journal(run_dir)
    truth = json.loads((run_dir / "verdict.json").read_text())["per_target"]
    truly = {t for t, j in truth.items() if j["reached_s"] is not None}
    verdict = judge(fault_events + kill_events, summary, central_log, live, plans, reached, truly)
    parked = parked_on(summary, json.loads((run_dir / "trace.json").read_text()))
    return ChaosRun(
        plan, launcher.returncode, stdout, summary, live, verdict, wall_s, run_dir, parked
    )

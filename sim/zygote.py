"""A fork server for `swarm up`'s children: the modules are imported once, not once per process.

Each child of `swarm up` (the sim, central, every agent) is a Python process that imports
numpy, scipy, numba, zenoh and our nodes and loads numba's compiled kernels before it does
anything: 1.3-2 CPU-s each, which on a 2-core machine made a 4-robot swarm take about 6 s to
come up, longer than its lockstep run. The zygote is one child that does that work once,
before any Zenoh session or thread of its own exists, and then forks a process per request.
A forked child is still a process of its own (its own pid, its own Zenoh session, its log,
its signals); it shares the imported modules' memory with its siblings until it writes them.

How a child is made, so that the launcher is its parent (it waits for it, reads its exit
status and signals it as it did a `subprocess.Popen`):
- the launcher is a child subreaper (PR_SET_CHILD_SUBREAPER): an orphan among its
  descendants is given to it, not to init;
- the zygote forks an intermediate process that forks the child and exits at once: the
  child, orphaned, is the launcher's. The zygote answers with the child's pid once the
  intermediate is reaped, so the launcher can wait for it from then on;
- the child then asks for SIGTERM when the launcher dies (PR_SET_PDEATHSIG), points its
  stdout and stderr at its log, takes its arguments and environment, gets its process title
  back (setproctitle: `ps` and /proc/PID/cmdline show `python -m agent --id 1 ...`, as
  before) and runs its module as `python -m` would.

The protocol is one JSON line per request on the zygote's stdin ({"module", "args", "log",
"env"}) and one JSON line per answer on its stdout ({"pid"} or {"error"}). The zygote exits
when its stdin closes. `ZENSWARM_ZYGOTE=0` turns it off (each child started by exec, as before).
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from messages.scenario import Scenario

PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36
READY = "ready"


def _prctl(option: int, value: int) -> None:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    if libc.prctl(option, value, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), f"prctl({option}) failed")


def die_with_parent() -> None:
    """In a child, before it runs: get SIGTERM when the launcher dies, however it dies."""
    _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def enabled() -> bool:
    return os.environ.get("ZENSWARM_ZYGOTE", "1") != "0"


WARM_FAMILIES = {"ground": "ground", "quadrotor": "flight"}  # vehicle kind -> sim/warm.py's


def preload_for(scenario: Scenario, mavlink: bool) -> list[str]:
    """What a run's children import and load: the entry points, the agents' node factory,
    central's allocators' numba kernels and the planners' of the kinds in the scenario
    (`warm:FAMILY`, sim/warm.py), and the autopilot stage on MAVLink links."""
    modules = ["sim.process", "central.process", "agent.process", "agent.config"]
    modules += ["agent.factory", "warm:allocators"]
    kinds = {v.kind for v in scenario.vehicles}
    modules += [f"warm:{family}" for kind, family in WARM_FAMILIES.items() if kind in kinds]
    return modules + (["agent.autopilot_serve"] if mavlink else [])


class Forked:
    """A child made by the zygote, with the part of `subprocess.Popen` that the launcher uses:
    pid, returncode, poll(), wait(timeout), send_signal(), terminate(), kill()."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: it is gone
                self.returncode = -signal.SIGKILL
                return self.returncode
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
            time.sleep(0.01)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class Zygote:
    """The launcher's side: start the zygote with the modules to preload, then `spawn`."""

    def __init__(self, preload: Sequence[str], log: IO[bytes]) -> None:
        _prctl(PR_SET_CHILD_SUBREAPER, 1)
        self.process = subprocess.Popen(
            [sys.executable, "-m", "sim.zygote", *preload],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            preexec_fn=die_with_parent,
            env=os.environ | {"PYTHONUNBUFFERED": "1"},
        )
        self._ready: bool | None = None  # not known until its first line is read

    def wait_ready(self) -> bool:
        """Whether the zygote has loaded its modules and serves (waits for it, the first
        time: the launcher starts it first and does other things meanwhile)."""
        if self._ready is None:
            self._ready = self._answer().get(READY) is True
            if not self._ready:
                self.close()
        return self._ready

    def _answer(self) -> dict[str, Any]:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        return json.loads(line) if line else {"error": "the zygote exited"}

    def spawn(self, module: str, args: Sequence[str], log_path: str, env: dict[str, str]) -> Forked:
        """A child running `python -m module args`, its output appended to log_path."""
        assert self.process.stdin is not None
        request = {"module": module, "args": list(args), "log": log_path, "env": env}
        self.process.stdin.write(json.dumps(request).encode() + b"\n")
        self.process.stdin.flush()
        answer = self._answer()
        if "pid" not in answer:
            raise OSError(f"the zygote could not start {module}: {answer.get('error')}")
        return Forked(int(answer["pid"]))

    def close(self) -> None:
        """Stop serving: the zygote exits when its stdin closes (its children live on)."""
        if self.process.stdin is not None and not self.process.stdin.closed:
            self.process.stdin.close()
        try:
            self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


# --- the zygote's side ---


def _preload(modules: Sequence[str]) -> None:
    from messages.lazy_imports import defer_filterpy_stats

    defer_filterpy_stats()  # as the entry points do: scipy.stats only if ever used
    import importlib

    for name in modules:
        if name.startswith("warm:"):  # load a family's numba kernels (sim/warm.py)
            from sim.warm import FAMILIES

            FAMILIES[name.removeprefix("warm:")][1]()
        else:
            importlib.import_module(name)


def _become(request: dict[str, Any], launcher: int) -> None:
    """In the child: the launcher's orphan by now; take the request's identity and run."""
    deadline = time.monotonic() + 5.0
    while os.getppid() != launcher and time.monotonic() < deadline:
        time.sleep(0.001)  # the intermediate is exiting: reparenting is a moment away
    die_with_parent()
    if os.getppid() != launcher:  # the launcher died meanwhile
        os._exit(1)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGPIPE, signal.SIG_IGN)  # as Python sets it at start
    log = os.open(request["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    os.close(null)
    sys.stdin = open(0, encoding="utf-8", closefd=False)  # noqa: SIM115
    sys.stdout = open(1, "w", buffering=1, encoding="utf-8", closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, encoding="utf-8", closefd=False)  # noqa: SIM115
    os.environ.clear()
    os.environ.update(request["env"])
    module, args = request["module"], request["args"]
    sys.argv = [module, *args]
    try:
        import setproctitle

        setproctitle.setproctitle(" ".join([sys.executable, "-m", module, *args]))
    except ImportError:  # only the title in ps is lost
        pass
    import runpy

    gc.enable()  # the zygote loaded with it off; the entry point turns it off again if it will
    code = 0
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
        if not isinstance(stop.code, int | None):
            print(stop.code, file=sys.stderr)
    except BaseException:  # noqa: BLE001 - reported as python -m would, then exit 1
        import traceback

        traceback.print_exc()
        code = 1
    import logging

    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _serve(launcher: int) -> None:
    out = sys.stdout
    for line in sys.stdin:
        try:
            request = json.loads(line)
        except ValueError as err:
            out.write(json.dumps({"error": f"not a request: {err}"}) + "\n")
            out.flush()
            continue
        read, write = os.pipe()
        middle = os.fork()
        if middle == 0:  # the intermediate
            os.close(read)
            child = os.fork()
            if child == 0:
                os.close(write)
                _become(request, launcher)
            os.write(write, f"{child}\n".encode())
            os._exit(0)
        os.close(write)
        with os.fdopen(read) as pipe:
            pid = pipe.readline().strip()
        os.waitpid(middle, 0)
        answer = {"pid": int(pid)} if pid else {"error": "fork failed"}
        out.write(json.dumps(answer) + "\n")
        out.flush()


def main(argv: Sequence[str] | None = None) -> int:
    modules = list(sys.argv[1:] if argv is None else argv)
    launcher = os.getppid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the children and the launcher
    gc.disable()
    try:  # set up here, with the environment whole: a child's title then fits (and shows)
        import setproctitle

        setproctitle.setproctitle(setproctitle.getproctitle())
    except ImportError:
        pass
    try:
        _preload(modules)
    except Exception as err:  # noqa: BLE001 - the launcher falls back to exec
        print(json.dumps({"error": f"preload failed: {err!r}"}), flush=True)
        return 1
    gc.collect()
    gc.freeze()  # what is loaded stays out of every child's collections (and shared)
    print(json.dumps({READY: True}), flush=True)
    _serve(launcher)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The fork server of `swarm up` (sim/zygote.py): a forked child is the launcher's own child
(it reads the exit status and signals it), runs its module as `python -m` would (arguments,
environment, __main__, exit code, a traceback in its log), keeps its command line in ps, and
gets SIGTERM when the launcher dies. Each case runs in a launcher process of its own, so that
the test's process does not become a child subreaper."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.integration.conftest import ROOT

LAUNCHER = """
import json, os, signal, sys, time
from sim.zygote import Zygote
log = open(sys.argv[1] + ".zygote", "wb")
zygote = Zygote([], log)
assert zygote.wait_ready()
env = dict(os.environ, ZYGOTE_TEST="from the request")
out = {"launcher": os.getpid(), "codes": []}
for what in sys.argv[2:]:
    child = zygote.spawn("tests.sim.zygote_child", [what], sys.argv[1], env)
    if what == "wait":
        time.sleep(1.0)  # it has printed and paused
        child.send_signal(signal.SIGTERM)
    out["codes"].append(child.wait(timeout=20))
zygote.close()
print(json.dumps(out))
"""


def launch(log: Path, *whats: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", LAUNCHER, str(log), *whats],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_a_forked_child_is_the_launchers_and_runs_its_module_as_python_m(tmp_path: Path) -> None:
    log = tmp_path / "child.log"
    out = launch(log, "3", "0", "raise", "wait")
    assert out["codes"] == [3, 0, 1, -signal.SIGTERM]  # read by the launcher: it is the parent
    lines = log.read_text().splitlines()
    facts = [json.loads(line) for line in lines if line.startswith("{")]
    assert [f["argv"] for f in facts] == [["3"], ["0"], ["raise"], ["wait"]]
    for fact in facts:
        assert fact["ppid"] == out["launcher"]
        assert fact["env"] == "from the request"
        assert fact["name"] == "__main__"
        assert "-m tests.sim.zygote_child" in fact["cmdline"]  # what ps shows
    assert any("RuntimeError: raised on purpose" in line for line in lines)  # its traceback


def test_a_forked_child_gets_sigterm_when_the_launcher_dies(tmp_path: Path) -> None:
    log = tmp_path / "child.log"
    launcher = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, str(log), "wait"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (log.exists() and log.read_text().strip()):
            time.sleep(0.05)
        child = json.loads(log.read_text().splitlines()[0])
        children = Path(f"/proc/{launcher.pid}/task/{launcher.pid}/children").read_text()
        titled = {int(p): Path(f"/proc/{p}/cmdline").read_bytes() for p in children.split()}
        (pid,) = [p for p, cmdline in titled.items() if b"zygote_child" in cmdline]
        assert child["ppid"] == launcher.pid
        launcher.kill()  # SIGKILL: nothing of the launcher's runs
        launcher.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and Path(f"/proc/{pid}").exists():
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            if state == "Z":
                break
            time.sleep(0.05)
        gone = not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text()
        assert gone, "the child outlived its launcher"
    finally:  # the launcher, the zygote and the child: one process group
        try:
            os.killpg(launcher.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        launcher.wait()

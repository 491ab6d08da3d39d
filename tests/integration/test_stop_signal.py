"""SIGTERM stops a process whichever of its threads the kernel hands it to.

A signal sent to a process goes to any one of its threads that does not block it; Zenoh runs
threads of its own. Python runs its handler in the main thread only, and a main thread in an
untimed wait (the router's stop.wait()) was never woken: the router took SIGTERM and kept
running until a SIGKILL (a test's teardown waited 10 s for it). Here the signal is sent to one
of Zenoh's threads on purpose (tgkill), and the router must still stop, and cleanly."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys

import pytest

from sim.children import wait_for_port
from sim.launcher import free_port
from tests.integration.conftest import ROOT

pytestmark = pytest.mark.integration
TGKILL = {"x86_64": 234, "aarch64": 131}  # the syscall's number (Linux)


@pytest.mark.skipif(
    sys.platform != "linux" or os.uname().machine not in TGKILL,
    reason="tgkill by syscall number: Linux on x86_64 or aarch64 only",
)
def test_sigterm_to_a_zenoh_thread_stops_the_router() -> None:
    port = free_port()
    router = subprocess.Popen(
        [sys.executable, "-m", "central.router", "--listen", f"tcp/127.0.0.1:{port}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        assert wait_for_port(port, 30.0), "the router did not listen"
        assert router.stderr is not None
        for line in router.stderr:  # its handlers are installed before it says so
            if b"router listening" in line:
                break
        others = [int(t) for t in os.listdir(f"/proc/{router.pid}/task") if int(t) != router.pid]
        assert others, "the router runs no thread but its main one"
        libc = ctypes.CDLL(None, use_errno=True)
        assert libc.syscall(TGKILL[os.uname().machine], router.pid, others[0], signal.SIGTERM) == 0
        code = router.wait(timeout=5.0)  # wait_for_stop looks every 0.2 s
        assert code == 0, router.stderr.read()
    finally:
        if router.poll() is None:
            os.killpg(router.pid, signal.SIGKILL)
            router.wait()

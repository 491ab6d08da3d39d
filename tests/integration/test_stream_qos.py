"""Streams drop under congestion in real time and block in lockstep (messages/topics.py
Qos.stream). A real router process and two real sessions; the reader's callback is held
while the publisher sends a burst of camera frames: the reader's queue fills, then the
router's transmit queue to it. Judged on how many frames the reader gets once released.
That queue is where one slow agent used to stall the others: the swarm-wide effect is
measured by tests/campaign/test_realtime_city64.py."""

from __future__ import annotations

import threading

import zenoh

from messages.header import Header
from messages.keys import Keys
from messages.sim import CameraFrame, Fix
from messages.transport import Shell, client_config
from sim.launcher import free_port
from tests.integration.conftest import Processes, wait_until

SAMPLES = 2000
# ~40 kB each, sent back to back: 80 MB, more than the loopback socket buffers and Zenoh's
# transmit queues hold, produced faster than they drain
FRAME = CameraFrame(
    header=Header(stamp_ns=1, sender="sim/0", seq=0),
    capture_ns=2,
    fixes=tuple(
        Fix(object_kind="vehicle", object_id=f"V{i}", x_m=1.0, y_m=2.0) for i in range(800)
    ),
    position_std_m=0.01,
)
PROBE = CameraFrame(header=FRAME.header, capture_ns=1, fixes=(), position_std_m=0.01)
HOLD_S = 3.0


def _burst(processes: Processes, lockstep: bool) -> int:
    """How many of SAMPLES frames published back to back the reader got."""
    endpoint, fleet = f"tcp/127.0.0.1:{free_port()}", "qos"
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    keys = Keys(fleet)
    counts = {"probe": 0, "frame": 0}
    lock = threading.Lock()

    release = threading.Event()

    def count(sample: zenoh.Sample) -> None:
        release.wait(60)
        with lock:
            counts["frame" if len(sample.payload.to_bytes()) > 1000 else "probe"] += 1

    with zenoh.open(client_config([endpoint])) as reader, zenoh.open(
        client_config([endpoint])
    ) as writer:
        reader.declare_subscriber(keys.camera, count)
        shell = Shell(writer, keys, "sim", 0)
        shell.set_lockstep(lockstep)
        release.set()
        wait_until(lambda: shell.publish(keys.camera, PROBE) or counts["probe"], 30, "the route")
        release.clear()
        done = threading.Event()

        def burst() -> None:
            for _ in range(SAMPLES):
                shell.publish(keys.camera, FRAME)
            done.set()

        threading.Thread(target=burst, daemon=True).start()
        # held 3 s: a blocked publisher waits that long for the reader. Not more: Zenoh closes
        # a link blocked for 5 s (transport/link/tx/queue/congestion_control/block)
        done.wait(HOLD_S)
        release.set()
        wait_until(done.is_set, 60, "the end of the burst")
        seen: list[int] = []

        def settled() -> bool:
            seen.append(counts["frame"])
            return seen[-1] == SAMPLES or (len(seen) > 20 and seen[-1] == seen[-21])

        wait_until(settled, 60, "the reader to settle")  # 2 s without a new frame
        return counts["frame"]


def test_in_real_time_a_burst_beyond_the_link_loses_samples(processes: Processes) -> None:
    received = _burst(processes, lockstep=False)
    assert 0 < received < SAMPLES


def test_in_lockstep_a_burst_beyond_the_link_loses_nothing(processes: Processes) -> None:
    assert _burst(processes, lockstep=True) == SAMPLES

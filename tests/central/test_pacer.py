"""Central's lockstep pacer (central/pacer.py): a barrier's batch waits for the reports it
names, in sender order; what never comes is waited for once, not on every tick after."""

from __future__ import annotations

from central.pacer import WAIT_FOR_REPORTS_S, Pacer
from messages.header import Header
from messages.sim import TickBarrier
from messages.vehicle import Health, HealthLevel


def _barrier(tick: int, health_seq: int) -> TickBarrier:
    header = Header(stamp_ns=tick * 50_000_000, sender="sim/0", seq=tick)
    return TickBarrier(
        header=header, tick=tick, sim_time_ns=tick * 50_000_000, reports={1: (-1, -1, health_seq)}
    )


def _health(seq: int) -> Health:
    header = Header(stamp_ns=0, sender="agent/1", seq=seq)
    return Health(header=header, vehicle_id=1, level=HealthLevel.OK)


def test_a_batch_waits_for_the_report_its_barrier_names() -> None:
    pacer = Pacer()
    assert pacer.offer(_barrier(1, health_seq=3), 0.0) == []
    [(now_s, batch, barrier)] = pacer.offer(_health(3), 0.01)
    assert batch == [_health(3)] and barrier is not None and now_s == 0.05


def test_a_report_that_never_comes_is_waited_for_once() -> None:
    """A restarted central never hears the Health sent before it subscribed: the first
    barrier naming it waits WAIT_FOR_REPORTS_S, the next ones naming it do not wait."""
    pacer = Pacer()
    assert pacer.offer(_barrier(1, health_seq=3), 0.0) == []
    assert pacer.poll(WAIT_FOR_REPORTS_S / 2) == []
    assert len(pacer.poll(WAIT_FOR_REPORTS_S + 0.01)) == 1
    assert len(pacer.offer(_barrier(2, health_seq=3), 1.0)) == 1  # at once
    assert pacer.offer(_barrier(3, health_seq=4), 1.1) == []  # a new one is waited for

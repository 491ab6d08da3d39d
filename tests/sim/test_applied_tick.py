"""Sensors.applied_tick names the actuation whose duties the vehicle ran on: the agent judges
its motors only from readings of its own newest one (agent/health/deadlines.py)."""

from __future__ import annotations

from messages.header import Header
from messages.sim import Actuation, Sensors
from sim.node import SimNode
from tests.sim.test_faults import KEYS, node

H = Header(stamp_ns=0, sender="agent/1", seq=0)


def _step(sim: SimNode, tick: int, duty: float) -> Sensors:
    sim.advance({1: Actuation(header=H, tick=tick, vehicle_id=1, duty_left=duty, duty_right=duty)})
    (reading,) = [m for k, m in sim.outputs() if k == KEYS.sensors(1)]
    return reading


def test_the_failsafe_stop_is_not_reported_as_the_agents_last_actuation() -> None:
    sim = node()  # two robots on an open field, no faults, no encoder noise
    for tick in range(10):
        reading = _step(sim, tick, 0.8)
    assert reading.applied_tick == 9 and reading.wheel_left_radps > 1.0
    # the agent's link watch fired: motors off, tick -1. The wheels stop; the reading must
    # not say they ran on tick 9's duty 0.8, or the agent calls them blocked
    for _ in range(10):
        reading = _step(sim, -1, 0.0)
    assert abs(reading.wheel_left_radps) < 0.5
    assert reading.applied_tick == -1


def test_an_overtaken_actuation_does_not_replace_the_newer_one() -> None:
    sim = node()  # two robots on an open field, no faults, no encoder noise
    for tick in range(10):
        _step(sim, tick, 0.8)
    reading = _step(sim, 4, -0.8)  # tick 4's answer arriving after tick 9's
    assert reading.applied_tick == 9
    assert sim.vehicles[1].duty_left == 0.8  # still tick 9's: the reading says so

"""The neighbour table: newest Intent per vehicle, range, and the degraded radio."""

from __future__ import annotations

import math

import numpy as np

from agent.neighbours import NeighbourTable
from messages.header import Header
from messages.vehicle import Intent


def intent(vid: int, x: float, stamp_s: float) -> Intent:
    return Intent(
        header=Header(stamp_ns=int(stamp_s * 1e9), sender=f"agent/{vid}", seq=0),
        vehicle_id=vid,
        position_m=(x, 0.0, 0.0),
        velocity_mps=(0.0, 0.0, 0.0),
        carrot_m=(x, 0.0, 0.0),
    )


def test_keeps_the_newest_of_each_other_vehicle_within_range() -> None:
    table = NeighbourTable(own_id=1, rng=np.random.default_rng(0))
    table.receive(intent(1, 0.0, 1.0), 1.0)  # our own: ignored
    table.receive(intent(2, 1.0, 2.0), 2.0)
    table.receive(intent(2, 1.5, 1.0), 2.0)  # older than what we have: ignored
    table.receive(intent(3, 9.0, 2.0), 2.0)  # beyond range
    near = table.within(0.0, 0.0, 3.0, 2.0)
    assert [(n.vehicle_id, n.position_m[0]) for n in near] == [(2, 1.0)]


def test_a_delayed_radio_makes_intents_known_only_after_the_delay() -> None:
    table = NeighbourTable(own_id=1, rng=np.random.default_rng(0))
    table.set_radio(delay_s=0.2, drop_fraction=0.0)
    table.receive(intent(2, 1.0, 5.0), 5.0)
    assert table.within(0.0, 0.0, 3.0, 5.19) == []
    assert [n.vehicle_id for n in table.within(0.0, 0.0, 3.0, 5.2)] == [2]


def test_a_lossy_radio_drops_the_stated_fraction() -> None:
    table = NeighbourTable(own_id=1, rng=np.random.default_rng(4))
    table.set_radio(delay_s=0.0, drop_fraction=0.2)
    count = 5000
    for k in range(count):
        table.receive(intent(2, 1.0, k * 0.05), k * 0.05)
    # binomial: std sqrt(n p (1-p)) = 28 messages; 4 std bound
    assert abs(table.dropped - 0.2 * count) <= 4 * math.sqrt(count * 0.2 * 0.8)
    assert table.received == count

"""Central's surveillance policy (central/surveillance/policy.py) and its wiring into central
(central/patrols.py): zones of the idle pool, redone when the pool changes, sent as Patrol.

Oracles: the zones are checked against the map itself (every obstacle-free cell reachable by a
unit in exactly one zone, each zone connected: scipy.ndimage.label), and the areas are counted
here from the labels, not read from the division."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np
import pytest
from scipy import ndimage

from agent.planning.grid import OccupancyGrid, scenario_grid
from central.config import central_config
from central.surveillance.policy import SETTLE_S, SurveillancePolicy
from messages.scenario import ScenarioError, load_scenario

CITY = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city_blocks.toml"
INFLATION_M = 0.09 + 0.11  # the city's body radius + [agent] inflation_margin_m's default
# The robots' starts in city_blocks.toml (one per corner of the city, 4 at (7.0, 7.0)).
UNITS = {1: (0.6, 0.6), 2: (10.2, 0.6), 3: (0.6, 7.0), 4: (7.0, 7.0)}


@pytest.fixture(scope="module")
def grid() -> OccupancyGrid:
    scenario, _ = load_scenario(CITY)
    return scenario_grid(scenario.map, INFLATION_M)


def test_division_waits_for_the_pool_to_settle_and_is_redone_when_it_changes(
    grid: OccupancyGrid,
) -> None:
    policy = SurveillancePolicy(grid)
    assert policy.update(0.0, UNITS) is None  # the pool just changed: not settled yet
    zones = policy.update(SETTLE_S, UNITS)
    assert zones is not None and zones.unit_ids == (1, 2, 3, 4)
    assert policy.update(SETTLE_S + 1.0, UNITS) is None  # unchanged: the zones stand
    three = {u: xy for u, xy in UNITS.items() if u != 2}  # unit 2 got a target: it leaves
    assert policy.update(2.0, three) is None
    left = policy.update(2.0 + SETTLE_S, three)
    assert left is not None and left.unit_ids == (1, 3, 4)
    back = policy.update(5.0 + SETTLE_S, UNITS) if policy.update(5.0, UNITS) is None else None
    assert back is not None and back.unit_ids == (1, 2, 3, 4)  # it arrived and is free again
    assert policy.divisions == 3
    assert policy.update(9.0, {}) is None and policy.update(9.0 + SETTLE_S, {}) is not None
    assert policy.zones is not None and policy.zones.unit_ids == ()


@pytest.mark.parametrize("pool", [(1, 2, 3, 4), (1, 3, 4), (2, 4)])
def test_each_unit_has_one_connected_zone_and_together_they_cover_the_free_area(
    grid: OccupancyGrid, pool: tuple[int, ...]
) -> None:
    zones = SurveillancePolicy(grid).divide(0.0, {u: UNITS[u] for u in pool})
    free = ~grid.blocked
    # This city is one connected street network: every obstacle-free cell is someone's.
    masks = [zones.zone(u) for u in pool]
    owners = np.sum(masks, axis=0)
    assert np.all(owners[free] == 1) and np.all(owners[~free] == 0)
    for unit, mask in zip(pool, masks, strict=True):
        _, parts = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
        assert parts == 1, f"unit {unit}'s zone has {parts} parts"


@pytest.mark.parametrize("pool", [(1, 2, 3, 4), (1, 3, 4), (2, 4)])
def test_the_zones_are_balanced(grid: OccupancyGrid, pool: tuple[int, ...]) -> None:
    """divide_area balances the cells a unit can stand on to its balance_tolerance (1.05, its
    default: the first partition at or under it is returned) when it gets there within its
    200 iterations, which this small city allows; the wall strips (cells near a block, seen
    but not entered) then go to the nearest zone, and they are a thin band along each zone's
    streets, so the whole zones stay within a few per cent more: 1.10, stated, not derived
    (measured 1.052, 1.022, 1.000 for the three pools)."""
    zones = SurveillancePolicy(grid).divide(0.0, {u: UNITS[u] for u in pool})
    standable = ~grid.inflated
    divided = [int((zones.zone(u) & standable).sum()) for u in pool]
    whole = [int(zones.zone(u).sum()) for u in pool]
    print(f"pool {pool}: standable cells {divided}, all free cells {whole}")
    assert max(divided) / min(divided) <= 1.05
    assert max(whole) / min(whole) <= 1.10


def test_the_option_is_off_by_default_and_a_bad_value_names_its_field() -> None:
    scenario, text = load_scenario(CITY)
    assert central_config(scenario).surveillance is False  # every older scenario: as before
    bad_text = text.replace('mode = "closest"', 'mode = "closest"\nsurveillance = "yes"')
    bad = msgspec.structs.replace(scenario, central={**scenario.central, "surveillance": "yes"})
    with pytest.raises(ScenarioError, match=r"field `central.surveillance` \(line \d+\)"):
        central_config(bad, bad_text, "bad.toml")

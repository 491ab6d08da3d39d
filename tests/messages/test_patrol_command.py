"""The Patrol command on the wire: its zone survives msgpack and is rebuilt cell for cell on
the agent's grid; it stays small; a zone that does not fit the grid is refused by the agent."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np
import pytest

from agent.inbound import AgentInbound
from agent.patrol import zone_mask
from agent.planning.grid import GridSpec, scenario_grid
from central.surveillance.policy import SurveillancePolicy
from messages.codec import encode
from messages.command import ZONE_RUNS_MAX, Command, Patrol
from messages.header import Header
from messages.keys import Keys
from messages.scenario import load_scenario
from messages.zone import zone_cells, zone_runs

CITY = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city_blocks.toml"
H = Header(stamp_ns=0, sender="central/0", seq=1)
# Zenoh's default batch is 64 KiB; a command should not come near it (4 KiB is 1/16).
SMALL_BYTES = 4096


def _patrol(mask: np.ndarray, spec: GridSpec) -> Patrol:
    runs = zone_runs(mask.ravel().tolist())
    return Patrol(
        header=H,
        vehicle_id=1,
        command_id=5,
        rows=spec.rows,
        cols=spec.cols,
        cell_m=spec.cell_m,
        zone_runs=runs,
    )


def test_each_zone_of_the_city_round_trips_through_msgpack_and_stays_small() -> None:
    scenario, _ = load_scenario(CITY)
    grid = scenario_grid(scenario.map, 0.2)
    starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
    zones = SurveillancePolicy(grid).divide(0.0, starts)
    for unit in zones.unit_ids:
        mask = zones.zone(unit)
        wire = encode(_patrol(mask, grid.spec))
        back = msgspec.msgpack.decode(wire, type=Command)
        assert isinstance(back, Patrol)
        assert np.array_equal(zone_mask(back, grid.spec), mask)
        assert len(wire) < SMALL_BYTES, (unit, len(wire))


@pytest.mark.parametrize("seed", range(5))
def test_random_masks_round_trip(seed: int) -> None:
    """Runs of any mask, first cell in or out, rebuild it (zone_cells is the inverse)."""
    rng = np.random.default_rng(seed)
    mask = rng.random(rng.integers(1, 400)) < rng.random()
    runs = zone_runs(mask.tolist())
    assert sum(runs) == mask.size
    assert zone_cells(runs, mask.size) == mask.tolist()


def test_too_many_runs_are_refused_by_the_decoder() -> None:
    spec = GridSpec.covering(10.8, 7.6, 0.1)
    checker = (np.indices((spec.rows, spec.cols)).sum(axis=0) % 2).astype(bool)
    runs = zone_runs(checker.ravel().tolist())
    assert len(runs) > ZONE_RUNS_MAX
    wire = encode(_patrol(checker, spec))
    with pytest.raises(msgspec.ValidationError, match="zone_runs"):
        msgspec.msgpack.decode(wire, type=Command)


def test_an_agent_refuses_a_zone_of_another_grid() -> None:
    scenario, _ = load_scenario(CITY)
    inbound = AgentInbound(1, Keys("t"), scenario.map)
    spec = inbound.spec
    good = _patrol(np.ones((spec.rows, spec.cols), dtype=bool), spec)
    wrong_grid = msgspec.structs.replace(good, command_id=6, rows=spec.rows + 1)
    short = msgspec.structs.replace(good, command_id=7, zone_runs=(0, spec.rows * spec.cols - 1))
    kept = inbound.admit([good, wrong_grid, short], None, -1)
    assert kept == [good]
    assert sum(inbound.rejections.rejected.values()) == 2


def test_a_follows_keep_in_round_trips_and_one_of_another_grid_is_refused() -> None:
    """Reaction mode (b): the Follow's keep-in is a zone like a Patrol's, rebuilt cell for
    cell; one that does not fit the agent's grid is refused like a Patrol's."""
    from messages.command import Follow, KeepIn

    scenario, _ = load_scenario(CITY)
    inbound = AgentInbound(1, Keys("t"), scenario.map)
    spec = inbound.spec
    mask = np.random.default_rng(3).random((spec.rows, spec.cols)) < 0.5
    keep_in = KeepIn(
        rows=spec.rows, cols=spec.cols, cell_m=spec.cell_m, zone_runs=zone_runs(mask.ravel())
    )
    good = Follow(header=H, vehicle_id=1, command_id=5, target_id="F1", keep_in=keep_in)
    decoded = msgspec.msgpack.decode(encode(good), type=Command)
    assert isinstance(decoded, Follow) and decoded.keep_in is not None
    assert np.array_equal(zone_mask(decoded.keep_in, spec), mask)
    plain = msgspec.msgpack.decode(
        encode(Follow(header=H, vehicle_id=1, command_id=6, target_id="F1")), type=Command
    )
    assert isinstance(plain, Follow) and plain.keep_in is None
    wrong = msgspec.structs.replace(
        good, command_id=7, keep_in=msgspec.structs.replace(keep_in, cols=spec.cols + 1)
    )
    kept = inbound.admit([good, wrong], None, -1)
    assert kept == [good]
    assert sum(inbound.rejections.rejected.values()) == 1

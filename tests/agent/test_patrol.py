"""The agent's patrol (agent/patrol.py, the Patrol rows of agent/mission.py): the mode and
task a Patrol leaves, the lane radius of a forward sector against the sim's own sensor model,
and the patrol's path: from where the unit stands onto the zone's loop, then closed laps."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from agent.mission import Effect, Event, Mission
from agent.patrol import SPIKE_M, cut_spikes, patrol_radius_m, plan_patrol, split_at_reversals
from agent.planning.grid import GridSpec, OccupancyGrid
from messages.command import GoTo, Patrol, Release
from messages.header import Header
from messages.scenario_free import GroundDetectionSpec
from messages.vehicle import Mode
from sim.targets.detection import GroundSensor, detect_ground

H = Header(stamp_ns=0, sender="central/0", seq=0)


def _patrol(command_id: int) -> Patrol:
    return Patrol(
        header=H, vehicle_id=1, command_id=command_id, rows=1, cols=1, cell_m=1.0, zone_runs=(0, 1)
    )


def test_a_patrol_drops_the_task_and_other_commands_replace_it() -> None:
    mission = Mission()
    goto = GoTo(header=H, vehicle_id=1, command_id=1, target_id="T", x_m=1.0, y_m=2.0)
    assert mission.command(goto) is Effect.START_LEG
    mission.on(Event.PATH_OK)
    assert mission.command(_patrol(2)) is Effect.PATROL
    assert (mission.mode, mission.task_id, mission.goal_xy, mission.route) == (
        Mode.PATROLLING,
        "",
        None,
        [],
    )
    assert mission.command(_patrol(2)) is None  # a resend
    assert mission.command(msgspec.structs.replace(goto, command_id=3)) is Effect.START_LEG
    assert mission.on(Event.PATH_OK) is Effect.FOLLOW and mission.mode is Mode.GOING
    mission.command(_patrol(4))
    assert mission.command(Release(header=H, vehicle_id=1, command_id=5)) is Effect.DROP_TASK
    assert mission.mode is Mode.IDLE


@pytest.mark.parametrize(("range_m", "fov_deg"), [(2.0, 90.0), (5.0, 60.0), (1.5, 270.0)])
def test_the_lane_radius_is_what_the_sims_sector_sees_beside_a_straight_lane(
    range_m: float, fov_deg: float
) -> None:
    """Oracle: the sim's detect_ground, a vehicle driving along y = 0 heading +x in 1 mm
    steps; the largest lateral offset it ever sees must be the radius (to 2 mm)."""
    sensor = GroundSensor(range_m=range_m, fov_rad=math.radians(fov_deg), noise_std_m=0.0)
    rng = np.random.default_rng(0)
    boxes = np.zeros((0, 4))

    def seen(h_m: float) -> bool:
        return any(
            detect_ground(1, (x, 0.0, 0.0), [(7, 0.0, h_m)], boxes, sensor, 0.0, rng)
            for x in np.arange(-range_m, 0.0, 0.001)
        )

    radius = patrol_radius_m(GroundDetectionSpec(range_m=range_m, fov_deg=fov_deg))
    assert seen(radius - 0.002) and not seen(radius + 0.002)


def test_the_patrol_joins_the_loop_at_its_nearest_vertex_and_its_pieces_close_a_lap() -> None:
    spec = GridSpec.covering(6.0, 4.0, 0.1)
    grid = OccupancyGrid.from_boxes(spec, [(2.0, 1.5, 4.0, 2.5)], 0.2)
    zone = np.ones((spec.rows, spec.cols), dtype=bool)
    here = (0.5, 0.5)
    patrol = plan_patrol(grid, zone, 1.0, here)
    assert patrol is not None
    loop = patrol.coverage.path_xy
    nearest = loop[np.argmin(np.hypot(*(loop - here).T))]
    pieces = patrol.pieces
    first = patrol.first
    assert np.allclose(first[0][0], here, atol=0.1)  # from where it stands (its cell's centre)
    assert np.allclose(first[-1][-1], nearest) and np.allclose(pieces[0][0], nearest)
    for a, b in zip(first, first[1:], strict=False):
        assert np.allclose(a[-1], b[0])
    assert 0.0 <= patrol.lead_m <= math.dist(here, nearest) * 1.5 + 2 * SPIKE_M
    for a, b in zip(pieces, pieces[1:] + pieces[:1], strict=True):
        assert np.allclose(a[-1], b[0])  # each piece begins where the last ended: a closed lap
    k = len(first)
    assert patrol.piece(k) is pieces[0] and patrol.piece(k + len(pieces)) is pieces[0]
    length_m = sum(float(np.sum(np.hypot(*np.diff(p, axis=0).T))) for p in pieces)
    # the loop, turned, less its spikes: each cut spike shortens it by at most 2 SPIKE_M
    assert length_m <= patrol.coverage.length_m + 1e-9
    assert length_m >= patrol.coverage.length_m - 2 * SPIKE_M * len(loop)
    for piece in pieces + first:  # no piece turns back on itself (pure pursuit stalls there)
        legs = np.diff(piece, axis=0)
        cos = np.sum(legs[:-1] * legs[1:], axis=1) / (
            np.hypot(*legs[:-1].T) * np.hypot(*legs[1:].T)
        )
        assert np.all(cos >= -0.9)
    # The pieces, sampled every 5 cm, never enter the inflated map (the planner's own grid).
    for piece in pieces:
        for a, b in zip(piece[:-1], piece[1:], strict=True):
            for t in np.linspace(0.0, 1.0, max(2, math.ceil(math.dist(a, b) / 0.05))):
                row, col = spec.world_to_cell(*(a + t * (b - a)))
                assert not grid.inflated[row, col]


def test_a_hairpin_is_split_at_its_tip_and_a_short_spike_is_cut() -> None:
    path = np.array([[0.45, 0.35], [0.45, 0.25], [1.25, 0.25], [1.65, 0.25], [1.65, 0.25]])
    long_back = np.vstack([path[:3], [[0.25, 0.25]], path[3:]])  # back 1 m, then on
    pieces = split_at_reversals(long_back)
    assert [p.tolist() for p in pieces] == [
        [[0.45, 0.35], [0.45, 0.25], [1.25, 0.25]],
        [[1.25, 0.25], [0.25, 0.25]],
        [[0.25, 0.25], [1.65, 0.25]],
    ]
    short_back = np.vstack([path[:2], [[0.25, 0.25]], path[2:]])  # 0.2 m back: cut off
    assert cut_spikes(short_back).tolist() == [
        [0.45, 0.35],
        [0.45, 0.25],
        [1.25, 0.25],
        [1.65, 0.25],
    ]

"""The geofence on the agent's planning map: the rasterised cells against an oracle
(matplotlib's Path for inside, a dense sampling of the edges for the distance), paths that never
enter a keep-out zone (checked against the polygon itself), and the way back into the keep-in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from agent.config import agent_config
from agent.factory import make_agent
from agent.pipeline.geofence import FenceGuard
from agent.planning.astar import PlanStatus, plan_path
from agent.planning.fence import fenced_grid, fenced_voxel_grid, polygon_cells
from agent.planning.flight_plan import FlightMapParams, FlightPlanner
from agent.planning.grid import GridSpec, scenario_grid
from messages.fence import GEOFENCE_BREACH, Geofence, GeofenceSpec, KeepOutZone
from messages.header import Header
from messages.keys import Keys
from messages.scenario import MapSpec, load_scenario
from tests.messages.test_fence import dense_boundary, star_polygon

ROOT = Path(__file__).resolve().parents[2]
INFLATION_M = 0.2  # the default: body 0.09 m + margin 0.11 m
WORLD = MapSpec(width_m=7.0, height_m=4.4, cell_m=0.1)
DIAMOND = ((3.5, 1.2), (4.3, 2.2), (3.5, 3.2), (2.7, 2.2))
KEEP_IN = ((0.4, 0.4), (6.6, 0.4), (6.6, 3.8), (0.4, 3.8))


SAMPLE_M = 4e-3  # the oracle's edge sampling: its distances err by at most half of it


def _gaps(points: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Each point's distance (m) to the nearest boundary sample."""
    return np.min(np.hypot(*(points[:, None, :] - boundary[None, :, :]).transpose(2, 0, 1)), 1)


def _centres(spec: GridSpec) -> np.ndarray:
    rows, cols = np.mgrid[0 : spec.rows, 0 : spec.cols]
    centre = 0.5 * spec.cell_m
    return np.column_stack([cols.ravel() * spec.cell_m, rows.ravel() * spec.cell_m]) + centre


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("outside", [False, True])
def test_polygon_cells_are_the_cells_that_meet_the_polygon(seed: int, outside: bool) -> None:
    rng = np.random.default_rng(seed)
    polygon = star_polygon(rng, int(rng.integers(3, 10)))
    spec = GridSpec.covering(6.0, 6.0, 0.1)
    cells = polygon_cells(spec, polygon, outside=outside).ravel()
    centres = _centres(spec)
    inside = MplPath(np.array(polygon)).contains_points(centres)
    boundary = dense_boundary(polygon, SAMPLE_M)
    gap = _gaps(centres, boundary)
    half_diagonal_m = 0.1 * math.sqrt(2.0) / 2.0
    # away from the rule's own edge by more than the sampling's error (half a step)
    sure = np.abs(gap - half_diagonal_m) > SAMPLE_M
    expected = (~inside if outside else inside) | (gap <= half_diagonal_m)
    assert np.array_equal(cells[sure], expected[sure])
    assert sure.sum() > 0.95 * sure.size


def _fenced() -> tuple[GeofenceSpec, object]:
    fence = GeofenceSpec(keep_in_m=KEEP_IN, keep_out=(KeepOutZone(polygon_m=DIAMOND),))
    return fence, fenced_grid(scenario_grid(WORLD, INFLATION_M), fence, INFLATION_M)


def _samples(points_xy: np.ndarray, step_m: float) -> np.ndarray:
    out = [points_xy[:1]]
    for a, b in zip(points_xy[:-1], points_xy[1:], strict=True):
        t = np.linspace(0.0, 1.0, max(2, math.ceil(float(np.linalg.norm(b - a)) / step_m) + 1))[1:]
        out.append(a + t[:, None] * (b - a))
    return np.concatenate(out)


@pytest.mark.parametrize(
    ("start", "goal"),
    [((1.0, 2.2), (6.0, 2.2)), ((1.0, 1.0), (6.0, 3.4)), ((2.0, 2.2), (5.0, 2.2))],
)
def test_a_path_never_enters_the_keep_out_zone_nor_leaves_the_keep_in(
    start: tuple[float, float], goal: tuple[float, float]
) -> None:
    fence, grid = _fenced()
    path = plan_path(grid, start, goal)  # type: ignore[arg-type]
    assert path.status is PlanStatus.OK
    straight = math.dist(start, goal)
    assert path.length_m > straight + 0.1  # the zone is in the way: the path goes round it
    points = _samples(path.points_xy, 0.01)
    assert not MplPath(np.array(DIAMOND)).contains_points(points).any()
    assert MplPath(np.array(KEEP_IN)).contains_points(points).all()
    # the clearance the map keeps: the inflation less half a cell's diagonal (fence.py)
    edges = np.concatenate(
        [dense_boundary(list(DIAMOND), SAMPLE_M), dense_boundary(list(KEEP_IN), SAMPLE_M)]
    )
    ahead = np.hypot(*(points - np.array(start)).T) > 0.15  # the start itself is given
    clearance_m = INFLATION_M - 0.1 * math.sqrt(2.0) / 2.0
    assert np.all(_gaps(points[ahead], edges) >= clearance_m - SAMPLE_M / 2)


def test_outside_the_keep_in_the_guard_plans_the_way_back_and_reports_the_breach() -> None:
    fence, grid = _fenced()
    keep_out = GeofenceSpec(keep_out=fence.keep_out)
    open_grid = fenced_grid(scenario_grid(WORLD, INFLATION_M), keep_out, INFLATION_M)
    guard = FenceGuard(fence, open_grid)
    inside = guard.step(1.0, 2.0, 0.0, grid)  # type: ignore[arg-type]
    assert not inside.outside and inside.condition is None and inside.way_back is None
    out = guard.step(0.9, 4.05, 1.0, grid)  # type: ignore[arg-type]
    assert out.outside and out.condition is not None and out.condition.code == GEOFENCE_BREACH
    assert out.way_back is not None and guard.returning and guard.breaches == 1
    end = out.way_back.points_xy[-1]
    assert not fence.outside_keep_in(*end)
    assert grid.is_free_xy(*end)  # type: ignore[attr-defined]
    # the nearest free point: straight below, within the inflation and a cell of the edge
    assert abs(end[0] - 0.9) < 0.1 and 3.8 - end[1] <= INFLATION_M + 0.15
    again = guard.step(0.9, 4.0, 1.1, grid)  # type: ignore[arg-type]
    assert again.outside and again.way_back is None  # on its way: no new plan


# A quadrotor's map (agent/config.py FlightConfig defaults; the OS4's 0.35 m body radius)
FLIGHT = FlightMapParams(voxel_m=0.25, clearance_m=0.6, floor_m=0.6, ceiling_m=6.0, cruise_m=2.0)
CITY = MapSpec(width_m=12.0, height_m=8.0)
SQUARE = ((5.0, 2.0), (7.0, 2.0), (7.0, 6.0), (5.0, 6.0))  # across the line y = 4


@pytest.mark.parametrize(("z_min_m", "z_max_m", "over"), [(-1e6, 1e6, False), (0.0, 1.0, True)])
def test_a_quadrotor_plans_round_a_zone_or_over_its_band(
    z_min_m: float, z_max_m: float, over: bool
) -> None:
    zone = KeepOutZone(polygon_m=SQUARE, z_min_m=z_min_m, z_max_m=z_max_m)
    planner = FlightPlanner.for_map(CITY, FLIGHT)
    fenced = fenced_voxel_grid(planner.grid, GeofenceSpec(keep_out=(zone,)), FLIGHT.clearance_m)
    path = FlightPlanner(fenced, FLIGHT).leg((2.0, 4.0, 2.0), (10.0, 4.0, 2.0))
    assert path.status is PlanStatus.OK
    points = _samples(path.points_xyz, 0.01)  # the polyline, every 1 cm (x, y, z)
    inside = MplPath(np.array(SQUARE)).contains_points(points[:, :2])
    in_band = (points[:, 2] >= z_min_m) & (points[:, 2] <= z_max_m)
    assert not (inside & in_band).any()
    if over:  # the band ends 1 m below the cruise: the straight line at 2 m is free
        assert path.length_m == pytest.approx(8.0, abs=0.01)
    else:  # round the square: past a corner at least, 2 m off the line (Pythagoras)
        assert path.length_m > 2 * math.hypot(4.0, 2.0)


def test_a_quadrotor_agent_takes_a_run_time_fence_into_its_map() -> None:
    """Central's Geofence reaches a quadrotor's planner: the zone's voxels become blocked,
    and the agent's version is the one it will acknowledge."""
    scenario, _ = load_scenario(ROOT / "sim" / "scenarios" / "city3d.toml")
    agent = make_agent(scenario.vehicles[0].id, scenario, agent_config(scenario), Keys("fence"))
    centre = (5.5, 5.5, 2.0)  # between the buildings, at the cruise altitude
    cell = agent.planner.grid.spec.world_to_voxel(*centre)  # type: ignore[union-attr]
    assert not agent.planner.grid.inflated[cell]  # type: ignore[union-attr]
    zone = KeepOutZone(polygon_m=((5.0, 5.0), (6.0, 5.0), (6.0, 6.0), (5.0, 6.0)))
    fence = Geofence(
        header=Header(stamp_ns=0, sender="central/0", seq=1),
        version=7,
        fence=GeofenceSpec(keep_out=(zone,)),
    )
    agent.step([fence])
    assert agent.fence_version == 7
    assert agent.planner.grid.inflated[cell]  # type: ignore[union-attr]

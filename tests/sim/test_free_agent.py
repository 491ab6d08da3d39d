"""Free agents over long seeded runs: never inside a box nor out of the map, never closer than
the guard distance, speed and turn rate within their bounds, and they do move about.

Oracle for the geometry: each box's boundary sampled every 1 cm and the point-in-box test
written here, not the module's clearance function."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.targets.free_agent import BoxWorld, FreeAgentParams, FreeAgentState, step

# A 40 m x 40 m city of 4 x 4 blocks of 7 m with 3 m streets (like city_blocks.toml, scaled).
BLOCKS = [
    (3.0 + 10.0 * i, 3.0 + 10.0 * j, 10.0 + 10.0 * i, 10.0 + 10.0 * j)
    for i in range(4)
    for j in range(4)
    if (i + j) % 3 != 2  # a few open squares
]
WORLD = BoxWorld.from_boxes(40.0, 40.0, BLOCKS)
SAMPLE_M = 1e-2


def _boundary_points(box: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = box
    xs = np.arange(x0, x1 + SAMPLE_M, SAMPLE_M)
    ys = np.arange(y0, y1 + SAMPLE_M, SAMPLE_M)
    return np.vstack(
        [
            np.column_stack([xs, np.full_like(xs, y0)]),
            np.column_stack([xs, np.full_like(xs, y1)]),
            np.column_stack([np.full_like(ys, x0), ys]),
            np.column_stack([np.full_like(ys, x1), ys]),
        ]
    )


BOUNDARY = np.vstack([_boundary_points(b) for b in BLOCKS])


def _independent_clearance(x: float, y: float) -> float:
    """Distance to the nearest sampled box boundary (sampling error <= SAMPLE_M / 2)."""
    inside = any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in BLOCKS)
    if inside:
        return -1.0
    d_boxes = float(np.min(np.hypot(BOUNDARY[:, 0] - x, BOUNDARY[:, 1] - y)))
    return min(d_boxes, x, y, 40.0 - x, 40.0 - y)


@pytest.mark.parametrize("seed", [1, 2])
def test_long_run_stays_clear_and_within_bounds(seed: int) -> None:
    params = FreeAgentParams()
    rng = np.random.default_rng(seed)
    state = FreeAgentState(target_id=seed, x_m=1.5, y_m=1.5, yaw_rad=0.3)
    dt_s = 0.1
    track = []
    for _ in range(4000):  # 400 s of sim time
        previous = state
        state = step(state, params, dt_s, rng, WORLD)
        track.append((state.x_m, state.y_m))
        assert 0.0 <= state.speed_mps <= params.max_speed_mps + 1e-12
        assert abs(state.turn_rate_radps) <= params.max_turn_rate_radps + 1e-12
        d_yaw = (state.yaw_rad - previous.yaw_rad + math.pi) % (2 * math.pi) - math.pi
        assert abs(d_yaw) <= params.max_turn_rate_radps * dt_s + 1e-9
        # A step is an arc of length <= max speed * dt.
        moved = math.hypot(state.x_m - previous.x_m, state.y_m - previous.y_m)
        assert moved <= params.max_speed_mps * dt_s + 1e-9
    xy = np.array(track)
    # Check every 5th pose against the sampled oracle (the full set is slow in pure Python),
    # plus every pose against the point-in-box test.
    for x, y in xy:
        assert not any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in BLOCKS)
        assert 0.0 < x < 40.0 and 0.0 < y < 40.0
    for x, y in xy[::5]:
        # The guard keeps clearance >= clearance_m / 2; the oracle's sampling error is
        # SAMPLE_M / 2.
        assert _independent_clearance(x, y) >= 0.5 * params.clearance_m - SAMPLE_M
    # It does roam: it visits cells of a 4 m grid in many places over 400 s.
    visited = {(int(x // 4), int(y // 4)) for x, y in xy}
    assert len(visited) >= 15
    # And the speeds vary (random arcs at variable speeds).
    assert np.ptp(np.hypot(*np.diff(xy, axis=0).T)) / dt_s > 0.5


def test_same_seed_same_run() -> None:
    params = FreeAgentParams()
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(9)
        state = FreeAgentState(target_id=1, x_m=1.5, y_m=20.0, yaw_rad=0.0)
        for _ in range(500):
            state = step(state, params, 0.1, rng, WORLD)
        runs.append(state)
    assert runs[0] == runs[1]

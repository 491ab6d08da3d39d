"""Paper Fig. 6 with the whole onboard stack: a 1 m square travelled three times, the robot's
left wheel 1.5x larger than its agent believes (a sim fault). The agent learns the radius
online (WheelEKF) and stays on the square. The paper reports 6 cm at most (a third of its
platform's width); the goal here was 3 cm (a sixth of our 18 cm platform). Measured over
seeds 1-6: 3.0-6.0 cm in all, every time during the first side, while the radius is being
learned (the agent drives at a quarter speed until it is); from the second lap on, at most
2.9 cm. A healthy robot on the same course: 2.2-3.6 cm. So the goal holds once the radius
is known, not over the first seconds.

The route stops at each corner (a FollowRoute of 12 stops), so corners are not cut, with a
1.5 cm arrival tolerance and a 0.25 m look-ahead. The test writes the figure to
$ZENSWARM_FIG_DIR/fig6.png (default: the test's temporary folder)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import msgspec
import numpy as np
import pytest

from messages.command import FollowRoute, RouteStop
from messages.header import Header
from messages.scenario import Scenario
from messages.vehicle import Mode
from sim.plot import deviation_from_paths, plot_trace
from tests.agent.loop import Loop

FIRST_LAP_BOUND_M = 0.065  # measured 3.0-6.0 cm (seeds 1-6), while learning the radius
LATER_LAPS_BOUND_M = 0.03  # measured at most 2.9 cm
HEALTHY_BOUND_M = 0.04  # measured 2.2-3.6 cm
H = Header(stamp_ns=0, sender="central/0", seq=0)
CORNERS = [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)]


def _scenario(fault: bool) -> Scenario:
    faults = [{"kind": "wheel_radius", "vehicle": 1, "wheel": "left", "scale": 1.5}]
    return msgspec.convert(
        {
            "name": "fig6-square",
            "map": {"width_m": 3.0, "height_m": 3.0, "cell_m": 0.05},
            "vehicles": [{"id": 1, "x_m": 1.0, "y_m": 1.0, "yaw_rad": 0.0}],
            "faults": faults if fault else [],
            "agent": {
                "pursuit": {"arrive_tolerance_m": 0.015, "lookahead_m": 0.25, "aligned_rad": 0.05}
            },
        },
        Scenario,
    )


def _run(fault: bool, seed: int = 1) -> tuple[Loop, np.ndarray, float]:
    """(loop, true track (t, x, y), sim time the first lap ended)."""
    loop = Loop(_scenario(fault), seed=seed)
    laps = [CORNERS[(i + 1) % 4] for i in range(12)]
    stops = tuple(RouteStop(target_id=f"C{i}", x_m=x, y_m=y) for i, (x, y) in enumerate(laps))
    loop.extra = [FollowRoute(header=H, vehicle_id=1, command_id=1, stops=stops)]
    true = []
    first_lap_s = math.inf
    while loop.agent.mode != Mode.ARRIVED and loop.sim.time_s < 200.0:
        loop.step()
        true.append((loop.sim.time_s, *loop.true_xy()))
        if len(loop.agent.visited) == 4:
            first_lap_s = min(first_lap_s, loop.sim.time_s)
    return loop, np.array(true), first_lap_s


def test_fig6_square_three_times(tmp_path: Path) -> None:
    loop, true, first_lap_s = _run(fault=True)
    assert loop.agent.mode == Mode.ARRIVED and len(loop.agent.visited) == 12
    square = [(0.0, CORNERS + [CORNERS[0]])]
    deviation = deviation_from_paths(true, square)
    worst = float(np.max(deviation))
    later = float(np.max(deviation[true[:, 0] > first_lap_s]))
    left, right = loop.agent.estimator.radii_m
    assert left == pytest.approx(0.045, rel=0.05) and right == pytest.approx(0.03, rel=0.05)
    assert worst <= FIRST_LAP_BOUND_M, f"max deviation {worst * 100:.2f} cm"
    assert later <= LATER_LAPS_BOUND_M, f"laps 2-3: {later * 100:.2f} cm"
    folder = Path(os.environ.get("ZENSWARM_FIG_DIR", tmp_path))
    folder.mkdir(parents=True, exist_ok=True)
    trace = {
        "scenario": "Fig. 6: 1 m square x3, left wheel 1.5x (learned online)",
        "obstacles": [],
        "map": [3.0, 3.0],
        "targets": {},
        "vehicles": {
            "1": {
                "true": true.tolist(),
                "estimated": [(s.header.stamp_ns / 1e9, s.x_m, s.y_m) for s in loop.states],
                "paths": square,
            }
        },
    }
    plot_trace(trace, folder / "fig6.png")
    assert (folder / "fig6.png").stat().st_size > 10_000
    print(
        f"fig6: max deviation {worst * 100:.2f} cm, {later * 100:.2f} cm in laps 2-3; "
        f"learned radii {left * 1000:.1f} / "
        f"{right * 1000:.1f} mm; figure {folder / 'fig6.png'}"
    )


def test_without_the_fault_the_square_is_kept_as_well() -> None:
    loop, true, _ = _run(fault=False)
    deviation = deviation_from_paths(true, [(0.0, CORNERS + [CORNERS[0]])])
    assert float(np.max(deviation)) <= HEALTHY_BOUND_M
    assert all(math.isclose(r, 0.03, rel_tol=0.05) for r in loop.agent.estimator.radii_m)

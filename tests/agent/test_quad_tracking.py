"""3D path tracking through the city (the paper's Fig. 8, for a quadrotor): one quadrotor of
sim/scenarios/city3d.toml flies its planned 3D path across the city at up to 1 m/s on its own
estimate (IMU, 25 Hz camera 40 ms late, barometer), in the real sim and agent nodes (one
process). The true deviation from the planned path stays under 10 cm (the issue's goal)."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from messages.scenario import TargetSpec, load_scenario
from messages.vehicle import Mode
from sim.batch import BatchRun

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"
DEVIATION_GOAL_M = 0.10  # issue 9: max true deviation from the planned path under 10 cm


def distance_to_polyline_m(point: np.ndarray, vertices: np.ndarray) -> float:
    """Euclidean distance from a point to a polyline (closest point on each segment)."""
    a, b = vertices[:-1], vertices[1:]
    d = b - a
    lengths2 = np.maximum((d * d).sum(axis=1), 1e-12)
    t = np.clip(((point - a) * d).sum(axis=1) / lengths2, 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - point, axis=1)))


def test_a_path_across_the_city_is_tracked_within_10_cm() -> None:
    scenario, _ = load_scenario(CITY3D)
    across = TargetSpec(id="far", x_m=13.2, y_m=8.8, z_m=2.5, appear_at_s=1.0)
    scenario = msgspec.structs.replace(scenario, vehicles=scenario.vehicles[:1], targets=(across,))
    run = BatchRun(scenario)
    agent, quad = run.agents[1], run.sim.quads[1]
    deviations, speeds, path = [], [], None
    while run.sim.time_s < 40.0 and not run.monitor.complete:
        run.step()
        if agent.mode is Mode.GOING:
            path = agent.path_m  # type: ignore[union-attr]
            deviations.append(distance_to_polyline_m(np.array(quad.state.position_m), path))
            speeds.append(float(np.linalg.norm(quad.state.velocity_mps)))
    assert run.monitor.complete and run.monitor.safe
    assert path is not None
    length_m = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    # across the city: at least the 2 m climb + the straight line on to the goal (16.49 m)
    assert length_m >= 2.0 + float(np.linalg.norm(np.subtract((13.2, 8.8, 2.5), (1, 1, 2)))) - 0.05
    assert max(speeds) > 0.95  # it did fly at the 1 m/s cruise speed
    assert max(deviations) < DEVIATION_GOAL_M, max(deviations)
    print(f"path {length_m:.2f} m, max deviation {max(deviations):.3f} m, {run.sim.time_s} s")

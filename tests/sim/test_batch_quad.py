"""Six quadrotors over the 3D city (sim/scenarios/city3d.toml), every node in one process
(sim/batch.py): every target reached, no contact and no crash, a steady hover after arrival,
and bids that are the agents' own 3D path lengths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from messages.scenario import load_scenario
from messages.vehicle import Mode
from sim.batch import BatchRun

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"
# Issue 9's hover requirement (tests/agent/test_cascade.py HOVER_REQUIREMENT_M): hold within
# 5 cm; judged from 1 s after the arrival (the stop's own settling is not the hover).
HOVER_REQUIREMENT_M = 0.05
SETTLE_S = 1.0

pytestmark = pytest.mark.slow  # ~15 s of wall time for 20 s of sim time at 100 Hz


@pytest.fixture(scope="module")
def flown() -> tuple[BatchRun, dict[int, float]]:
    """The run to the end of its targets plus 5 s of hover; the worst hover error per vehicle
    (true 3D distance to its hold point, from SETTLE_S after arrival)."""
    scenario, _ = load_scenario(CITY3D)
    run = BatchRun(scenario)
    arrived_at: dict[int, float] = {}
    worst: dict[int, float] = {}
    done_at: float | None = None
    while run.sim.time_s < scenario.success.time_limit_s:
        run.step()
        if run.monitor.complete and done_at is None:
            done_at = run.sim.time_s
        if done_at is not None and run.sim.time_s > done_at + 5.0:
            break
        for vid, quad in run.sim.quads.items():
            agent = run.agents[vid]
            hold = getattr(agent, "hold_m", None)
            if agent.mode is not Mode.ARRIVED or hold is None:
                arrived_at.pop(vid, None)
                continue
            since = arrived_at.setdefault(vid, run.sim.time_s)
            if run.sim.time_s - since >= SETTLE_S:
                error = float(np.linalg.norm(np.subtract(quad.state.position_m, hold)))
                worst[vid] = max(worst.get(vid, 0.0), error)
    return run, worst


def test_every_target_is_reached_without_contact_or_crash(
    flown: tuple[BatchRun, dict[int, float]],
) -> None:
    run, _ = flown
    summary = run.monitor.summary()
    assert run.monitor.complete, [(t["target_id"], t["reached_s"]) for t in summary["targets"]]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    assert summary["crashes"] == []
    assert run.monitor.success
    for target in summary["targets"]:
        assert target["reach_error_m"] <= run.sim.scenario.success.reach_radius_m


def test_the_hover_after_arrival_holds_within_5_cm(
    flown: tuple[BatchRun, dict[int, float]],
) -> None:
    _, worst = flown
    assert set(worst) == {1, 2, 3, 4, 5, 6}  # every unit hovered at a target
    assert max(worst.values()) < HOVER_REQUIREMENT_M, worst


def test_bids_are_3d_path_lengths_with_the_climb(
    flown: tuple[BatchRun, dict[int, float]],
) -> None:
    """The first round's bids (every unit on the ground at its start): a climb to the cruise
    altitude (2 m) then a polyline to the target, so by the triangle inequality each bid is
    at least 2 m + the 3D distance from above the start to the target's hover point; the
    2D costs of ground robots would miss the climb, and the 3D ones are all there."""
    run, _ = flown
    scenario = run.sim.scenario
    starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
    first = run.monitor.assignments[0]
    target = next(t for t in scenario.targets if t.id == first.target_id)
    goal = np.array([target.x_m, target.y_m, target.z_m or 2.0])
    assert set(first.bids) == set(starts)
    for vid, bid in first.bids.items():
        above_start = np.array([*starts[int(vid)], 2.0])
        assert bid.reachable
        # planned from the estimate, not the true start: within 5 cm (5 sigma of the 1 cm
        # camera) of it, which moves the bound by at most that much
        assert bid.path_length_m >= 2.0 + float(np.linalg.norm(goal - above_start)) - 0.05
    lengths = {int(v): bid.path_length_m for v, bid in first.bids.items()}
    assert first.vehicle_id == min(lengths, key=lambda v: lengths[v])  # closest mode

"""Tracker: velocity against a closed-form constant-velocity truth, NEES/NIS consistency over
Monte-Carlo runs (chi-square bounds), the M-of-N / lost lifecycle, out-of-order sightings,
gating association without ids, fusion of two vehicles, and a free agent seen anonymously by
two quadrotors."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from agent.estimation import cv_filter
from central.tracking.tracker import MultiTargetTracker, TrackerParams, TrackStatus
from sim.targets.detection import DownwardSensor, detect_downward
from sim.targets.free_agent import BoxWorld, FreeAgentParams, FreeAgentState, step


@dataclass(frozen=True)
class Fix:
    target_id: int | None
    x_m: float
    y_m: float
    stamp_s: float
    sensor_id: int = 1
    noise_std_m: float = 0.1


@pytest.mark.parametrize("seed", range(4))
def test_velocity_of_a_constant_velocity_target(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sigma, v = 0.1, np.array([0.7, -0.4])
    times = np.arange(0.0, 10.0 + 1e-9, 0.1)  # n = 101 fixes over T = 10 s
    # Almost no process noise and a wide velocity prior: the KF is then the least-squares
    # line fit, whose slope has std sigma / sqrt(sum (t - mean t)^2) per axis (closed form).
    tracker = MultiTargetTracker(TrackerParams(accel_psd_m2ps3=1e-9, init_speed_std_mps=100.0))
    for t in times:
        x, y = np.array([2.0, 3.0]) + v * t + rng.normal(0.0, sigma, 2)
        (track,) = tracker.step([Fix(7, x, y, t, noise_std_m=sigma)], t)
    sigma_v = sigma / math.sqrt(np.sum((times - times.mean()) ** 2))  # 3.4 mm/s
    assert abs(track.vx_mps - v[0]) < 4 * sigma_v and abs(track.vy_mps - v[1]) < 4 * sigma_v
    # The filter's own velocity std is the least-squares one (to 5 %).
    assert math.sqrt(track.covariance[1, 1]) == pytest.approx(sigma_v, rel=0.05)
    assert track.speed_mps == pytest.approx(math.hypot(*v), abs=6 * sigma_v)
    assert track.status is TrackStatus.CONFIRMED


def test_nees_and_nis_are_chi_square_over_runs() -> None:
    q, sigma, dt, steps, runs = 0.5, 0.2, 0.2, 60, 50
    params = TrackerParams(accel_psd_m2ps3=q, init_speed_std_mps=1.0, lost_after_s=100.0)
    rng = np.random.default_rng(3)
    nees = np.zeros((runs, steps))
    nis = np.zeros((runs, steps - 1))
    F, Q = cv_filter.transition(dt), cv_filter.process_noise(dt, q)
    for r in range(runs):
        # Truth drawn from the filter's own model: x0's velocity from the prior N(0, 1).
        truth = np.array([0.0, rng.normal(0, 1.0), 0.0, rng.normal(0, 1.0)])
        tracker = MultiTargetTracker(params)
        for k in range(steps):
            if k:
                truth = F @ truth + rng.multivariate_normal(np.zeros(4), Q)
            z = truth[[0, 2]] + rng.normal(0.0, sigma, 2)
            (track,) = tracker.step([Fix(1, z[0], z[1], k * dt, noise_std_m=sigma)], k * dt)
            est = np.array([track.x_m, track.vx_mps, track.y_m, track.vy_mps])
            err = est - truth
            nees[r, k] = err @ np.linalg.solve(track.covariance, err)
            if k:
                nis[r, k - 1] = track.nis
    # Per step, the mean over runs of a chi-square(d) is chi-square(d * runs) / runs; 95 %
    # two-sided bounds, so about 5 % of steps fall outside when consistent. Steps are not
    # independent, so allow up to 15 % (9 of 60) outside.
    for values, dof in ((nees, 4), (nis, 2)):
        mean = values.mean(axis=0)
        lo = stats.chi2.ppf(0.025, dof * runs) / runs
        hi = stats.chi2.ppf(0.975, dof * runs) / runs
        assert np.mean((mean < lo) | (mean > hi)) <= 0.15
        # Over all samples the mean is dof; its std is at most sqrt(2 dof / runs) (steps
        # positively correlated, runs independent): a 4-sigma band.
        assert abs(values.mean() - dof) < 4 * math.sqrt(2 * dof / runs)


def test_lifecycle_m_of_n_and_lost() -> None:
    params = TrackerParams(confirm_hits=3, confirm_window=5, lost_after_s=3.0)
    tracker = MultiTargetTracker(params)
    seen = {0: [1, 2], 1: [1, 2], 2: [2], 3: [1], 4: [], 5: [], 6: []}  # scan -> target ids
    status: dict[int, list[TrackStatus]] = {1: [], 2: []}
    for scan, ids in seen.items():
        out = tracker.step([Fix(i, float(i), 0.0, float(scan)) for i in ids], float(scan))
        for est in out:
            status[est.target_id].append(est.status)
    # Target 1: hits in scans 0, 1, 3 -> confirmed at its 3rd hit (scan 3, within 5 scans).
    assert status[1][:4] == [TrackStatus.TENTATIVE] * 3 + [TrackStatus.CONFIRMED]
    # Its last sighting is at t = 3 s: at t = 6 s, 3 s later, not yet lost (strictly more).
    assert status[1][-1] is TrackStatus.CONFIRMED
    # Target 2: hits in scans 0, 1, 2 -> confirmed at scan 2; last seen t = 2, so at t = 6
    # (6 - 2 = 4 > 3 s) it is reported LOST once, then gone.
    assert status[2][2] is TrackStatus.CONFIRMED
    assert status[2][-1] is TrackStatus.LOST and len(status[2]) == 7
    out = tracker.step([], 7.0)  # 4 s since t = 3 s: target 1 is lost now
    assert [(e.target_id, e.status) for e in out] == [(1, TrackStatus.LOST)]
    assert tracker.step([], 8.0) == []
    # A one-hit track is deleted after its 5th scan without reaching 3 hits.
    other = MultiTargetTracker(params)
    counts = [len(other.step([Fix(9, 0.0, 0.0, 0.0)] if k == 0 else [], 0.1 * k)) for k in range(6)]
    assert counts == [1, 1, 1, 1, 0, 0] and other.deleted == 1


def test_out_of_order_sightings_equal_in_order_processing() -> None:
    rng = np.random.default_rng(5)
    fixes = [
        Fix(3, 0.5 * t + rng.normal(0, 0.1), 1.0 + rng.normal(0, 0.1), t)
        for t in np.arange(0, 4, 0.1)
    ]
    in_order = MultiTargetTracker()
    for f in fixes:
        (a,) = in_order.step([f], f.stamp_s)
    # Delivered in scans of 5 with their order reversed, and one 0.5 s late.
    shuffled = MultiTargetTracker()
    late = fixes[17]
    batches = [fixes[i : i + 5] for i in range(0, len(fixes), 5)]
    for k, batch in enumerate(batches):
        batch = [f for f in batch if f is not late][::-1]
        if k == 4:
            batch.append(late)  # stamp 1.7 s, delivered with the 2.0-2.4 s scan
        for f in batch:
            (b,) = shuffled.step([f], max(x.stamp_s for x in batch))
    assert np.allclose(
        [b.x_m, b.y_m, b.vx_mps, b.vy_mps], [a.x_m, a.y_m, a.vx_mps, a.vy_mps], atol=1e-9
    )
    assert np.allclose(b.covariance, a.covariance, atol=1e-12)
    # Older than the 2 s window: dropped and counted.
    shuffled.step([Fix(3, 0.0, 1.0, 0.5)], 4.0)
    assert shuffled.dropped_late == 1


def test_gating_keeps_two_anonymous_targets_apart_and_rejects_clutter() -> None:
    rng = np.random.default_rng(8)
    tracker = MultiTargetTracker(TrackerParams(lost_after_s=10.0))
    # Two targets 4 m apart moving in parallel, and one far clutter point now and then.
    for k in range(50):
        t = 0.2 * k
        fixes = [
            Fix(None, 0.5 * t + rng.normal(0, 0.1), 0.0 + rng.normal(0, 0.1), t),
            Fix(None, 0.5 * t + rng.normal(0, 0.1), 4.0 + rng.normal(0, 0.1), t),
        ]
        if k % 7 == 3:
            fixes.append(Fix(None, 30.0 + rng.uniform(-5, 5), 30.0, t))
        out = tracker.step(fixes, t)
    confirmed = sorted((e for e in out if e.status is TrackStatus.CONFIRMED), key=lambda e: e.y_m)
    assert len(confirmed) == 2
    assert confirmed[0].hits == 50 and confirmed[1].hits == 50  # every fix to its own track
    assert abs(confirmed[0].y_m) < 0.3 and abs(confirmed[1].y_m - 4.0) < 0.3
    for e in confirmed:
        # q = 0.5 m^2/s^3 lets the velocity wander: judge it by the filter's own std.
        assert abs(e.vx_mps - 0.5) < 4 * math.sqrt(e.covariance[1, 1])
    # Clutter spawned tentative tracks that never confirmed (1 hit each, deleted).
    assert tracker.deleted >= 5


def test_two_vehicles_fuse_into_one_track_with_smaller_variance() -> None:
    rng = np.random.default_rng(2)
    alone, fused = MultiTargetTracker(), MultiTargetTracker()
    for k in range(40):
        t = 0.1 * k
        truth = (0.3 * t, 0.0)
        f1 = Fix(4, truth[0] + rng.normal(0, 0.1), rng.normal(0, 0.1), t, sensor_id=1)
        f2 = Fix(4, truth[0] + rng.normal(0, 0.3), rng.normal(0, 0.3), t, 2, 0.3)
        (a,) = alone.step([f1], t)
        out = fused.step([f2, f1], t)
        assert len(out) == 1
    (b,) = out
    assert b.covariance[0, 0] < a.covariance[0, 0] and b.covariance[1, 1] < a.covariance[1, 1]
    assert b.hits == 80


def test_tracks_a_free_agent_seen_anonymously_by_two_quadrotors() -> None:
    world = BoxWorld.from_boxes(30.0, 30.0, [(10.0, 10.0, 20.0, 20.0)])
    agent_params = FreeAgentParams()
    rng = np.random.default_rng(12)
    agent = FreeAgentState(target_id=1, x_m=5.0, y_m=5.0, yaw_rad=0.0)
    sensor = DownwardSensor(half_angle_rad=math.radians(45.0), noise_std_m=0.2, report_ids=False)
    tracker = MultiTargetTracker()
    pos_err, speed_err, velocity_var = [], [], []
    for k in range(600):  # 60 s at 10 Hz
        t = 0.1 * k
        agent = step(agent, agent_params, 0.1, rng, world)
        truth = [(1, agent.x_m, agent.y_m)]
        # Two quadrotors at 30 m over opposite corners, footprints of 30 m: both see it,
        # the second 50 ms later.
        fixes = detect_downward(1, (0.0, 0.0, 30.0), truth, sensor, t, rng)
        fixes += detect_downward(2, (30.0, 30.0, 30.0), truth, sensor, t + 0.05, rng)
        out = tracker.step(fixes, t + 0.05)
        if k >= 100:  # after 10 s of settling
            (track,) = [e for e in out if e.status is TrackStatus.CONFIRMED]
            # Compare at the track's stamp (the second fix, 50 ms after the agent's pose).
            x = agent.x_m + agent.speed_mps * math.cos(agent.yaw_rad) * 0.05
            y = agent.y_m + agent.speed_mps * math.sin(agent.yaw_rad) * 0.05
            pos_err.append(math.hypot(track.x_m - x, track.y_m - y))
            speed_err.append(track.speed_mps - agent.speed_mps)
            velocity_var.append(track.covariance[1, 1] + track.covariance[3, 3])
    # Requirement: the fused track beats one raw fix (RMS 0.2 * sqrt(2) = 0.28 m; measured
    # 0.14 m). V_free for eq. 3: |speed error| <= |velocity error|, whose mean square is
    # P_vx + P_vy if the filter is consistent on this manoeuvring target (measured: 0.21 m/s
    # RMS against a bound of 0.59 m/s).
    assert math.sqrt(np.mean(np.square(pos_err))) < 0.2 * math.sqrt(2)
    assert math.sqrt(np.mean(np.square(speed_err))) < math.sqrt(np.mean(velocity_var))
    assert tracker.started == 1  # one target, one track: every anonymous fix associated

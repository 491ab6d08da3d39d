"""Tests of the wheel-radius-learning EKF: paper Fig. 6 in closed loop, consistency (NIS, NEES),
and delayed, out-of-order, too-old and missing camera fixes."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.stats import chi2

from agent.control.pi import PIGains, WheelSpeedController
from agent.estimation.kalman import EstimatorParams, PoseEstimator
from agent.estimation.wheel_ekf import WheelEKF, WheelEKFParams, motion
from agent.guidance.pure_pursuit import PathTracker, PursuitParams
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, body_to_wheels, step

VEHICLE = DiffDriveParams()  # wheel radius 3 cm, axle 0.15 m, body radius 9 cm
NOMINAL_RADIUS_M = VEHICLE.wheel_radius_m
FILTER = WheelEKFParams()
DT_S = 0.05
PHYSICS_SUBSTEPS = 4
CAMERA_EVERY = 2  # 10 Hz fixes at 20 Hz odometry
CAMERA_STD_M = 0.01
ENCODER_STD_RADPS = 0.05
FAULT_SCALE = 1.5  # paper Fig. 6: the true left wheel is 1.5x larger than the agent believes
SIDE_M = 1.0
SQUARE = np.array([(0.0, 0.0), (SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M), (0.0, 0.0)])
THREE_LAPS = np.vstack([SQUARE, SQUARE[1:], SQUARE[1:]])
LAP_M = 4.0 * SIDE_M
MAX_S = 60.0  # three laps take about 34 s

# Measured with seed 0 (the figures in the comments); bounds leave ~10 % for platform noise.
# Paper: 6 cm. The 3 cm goal is not reachable with the default PursuitParams: pure pursuit with
# a 0.3 m lookahead cuts each corner by 6.3 cm even for a healthy robot driven on its true pose.
GUIDANCE_FLOOR_M = 0.0635  # measured 0.0635 m: healthy wheels, true pose, no noise
MAX_DEVIATION_WHEEL_EKF_M = 0.075  # measured 0.0685 m, in lap 1 while the radii are learned
# Laps 2 and 3 (radii learned): distance from the path the healthy robot drives (the paper's
# ROB_sim path).
MAX_DEVIATION_FROM_HEALTHY_PATH_M = 0.012  # measured 0.0093 m
RADIUS_TOLERANCE = 0.05  # learned left radius within 5 % of the true 1.5 x nominal


def _distance_to_polyline(points_xy: np.ndarray, path_xy: np.ndarray) -> np.ndarray:
    """Distance (N,) from each point (N, 2) to the polyline (M, 2), metres."""
    a, ab = path_xy[:-1], np.diff(path_xy, axis=0)
    keep = np.einsum("ij,ij->i", ab, ab) > 0.0
    a, ab = a[keep], ab[keep]
    offset = points_xy[:, None, :] - a[None, :, :]  # (N, M, 2)
    t = np.clip(np.einsum("nmk,mk->nm", offset, ab) / np.einsum("mk,mk->m", ab, ab), 0.0, 1.0)
    gap = offset - t[:, :, None] * ab[None, :, :]
    return np.asarray(np.min(np.hypot(gap[..., 0], gap[..., 1]), axis=1))


@dataclass
class SquareRun:
    positions_xy: np.ndarray  # true position after every physics substep, (N, 2), metres
    lap: np.ndarray  # lap (0, 1, 2) of each sample, by the tracker's progress
    radii_m: np.ndarray  # estimated (left, right) after each prediction, (K, 2)
    nis: np.ndarray  # per camera fix
    arrived: bool


def _square_laps(
    estimator: WheelEKF | PoseEstimator | None, radius_left_m: float, seed: int
) -> SquareRun:
    """Three laps of the square in closed loop: estimate -> pure pursuit -> wheel setpoints
    (with the estimated radii) -> PI -> the true robot. estimator None: guidance on the true
    pose, noiseless sensors (the guidance floor)."""
    rng = np.random.default_rng(seed)
    tracker = PathTracker(THREE_LAPS, PursuitParams())
    wheels = WheelSpeedController(PIGains(), VEHICLE.max_wheel_speed_radps)
    truth = DiffDriveState(0.0, 0.0, 0.0)
    encoder_std = 0.0 if estimator is None else ENCODER_STD_RADPS
    measured = (0.0, 0.0)
    positions, laps, radii, nis = [], [], [], []
    arrived = False
    for tick in range(1, round(MAX_S / DT_S) + 1):
        pose = (truth.x_m, truth.y_m, truth.yaw_rad) if estimator is None else estimator.pose
        out = tracker.update(*pose)
        if out.arrived:
            arrived = True
            break
        lap = min(int((tracker.length_m - out.remaining_m) // LAP_M), 2)
        radius = estimator.radii_m if isinstance(estimator, WheelEKF) else (NOMINAL_RADIUS_M,) * 2
        left_mps, right_mps = body_to_wheels(
            out.speed_mps, out.turn_rate_radps, 1.0, VEHICLE.axle_length_m
        )
        duty = wheels.update(left_mps / radius[0], right_mps / radius[1], *measured, DT_S)
        # Encoders report the mean wheel speed over the step (as the sim node does).
        mean_left = mean_right = 0.0
        for _ in range(PHYSICS_SUBSTEPS):
            before = truth
            truth = step(truth, VEHICLE, *duty, DT_S / PHYSICS_SUBSTEPS, radius_left_m)
            mean_left += 0.5 * (before.wheel_left_radps + truth.wheel_left_radps)
            mean_right += 0.5 * (before.wheel_right_radps + truth.wheel_right_radps)
            positions.append((truth.x_m, truth.y_m))
            laps.append(lap)
        noise = rng.normal(0.0, encoder_std, 2)
        measured = (
            mean_left / PHYSICS_SUBSTEPS + noise[0],
            mean_right / PHYSICS_SUBSTEPS + noise[1],
        )
        if isinstance(estimator, WheelEKF):
            estimator.predict(*measured, DT_S, now_s=tick * DT_S)
            radii.append(estimator.radii_m)
        elif estimator is not None:
            estimator.predict(*measured, DT_S)
        if estimator is not None and tick % CAMERA_EVERY == 0:
            fix = np.array([truth.x_m, truth.y_m]) + rng.normal(0.0, CAMERA_STD_M, 2)
            nis.append(estimator.update_position(float(fix[0]), float(fix[1])))
    return SquareRun(np.array(positions), np.array(laps), np.array(radii), np.array(nis), arrived)


@pytest.fixture(scope="module")
def healthy_path() -> SquareRun:
    return _square_laps(None, NOMINAL_RADIUS_M, seed=0)


def test_fig6_systematic_error_is_learned_and_corrected(healthy_path: SquareRun) -> None:
    true_left_m = FAULT_SCALE * NOMINAL_RADIUS_M
    run = _square_laps(WheelEKF(0.0, 0.0, 0.0, FILTER), true_left_m, seed=0)
    assert run.arrived and np.all(np.diff(run.lap) >= 0) and run.lap[-1] == 2
    deviation = _distance_to_polyline(run.positions_xy, SQUARE)
    floor = _distance_to_polyline(healthy_path.positions_xy, SQUARE).max()
    assert floor == pytest.approx(GUIDANCE_FLOOR_M, abs=0.002)
    assert floor > 0.03  # why the 3 cm goal is out of reach of the default pursuit tuning
    assert deviation.max() <= MAX_DEVIATION_WHEEL_EKF_M
    # Once the radii are learned the faulty robot drives the healthy robot's path.
    learned = run.lap >= 1
    from_healthy = _distance_to_polyline(
        run.positions_xy[learned][::PHYSICS_SUBSTEPS], healthy_path.positions_xy[::2]
    )
    assert from_healthy.max() <= MAX_DEVIATION_FROM_HEALTHY_PATH_M
    # The learned radii, at the end and throughout laps 2 and 3 (one prediction per tick).
    lap_per_tick = run.lap[::PHYSICS_SUBSTEPS]
    left, right = run.radii_m[:, 0], run.radii_m[:, 1]
    assert abs(left[-1] / true_left_m - 1.0) < RADIUS_TOLERANCE
    assert np.all(np.abs(left[lap_per_tick >= 1] / true_left_m - 1.0) < RADIUS_TOLERANCE)
    assert np.all(np.abs(right[lap_per_tick >= 1] / NOMINAL_RADIUS_M - 1.0) < RADIUS_TOLERANCE)

    # The old filter, same sensors and noise settings, no radius estimate: it trusts its biased
    # odometry, its heading runs away and the robot never completes the laps.
    old = _square_laps(
        PoseEstimator(0.0, 0.0, 0.0, EstimatorParams(wheel_speed_std_radps=ENCODER_STD_RADPS)),
        true_left_m,
        seed=0,
    )
    old_deviation = _distance_to_polyline(old.positions_xy, SQUARE)
    assert not old.arrived
    assert deviation.max() < 0.5 * old_deviation.max()


def test_healthy_vehicle_radii_stay_nominal_and_nis_is_chi_square() -> None:
    run = _square_laps(WheelEKF(0.0, 0.0, 0.0, FILTER), NOMINAL_RADIUS_M, seed=1)
    assert run.arrived
    settled = run.radii_m[round(3.0 / DT_S) :]
    assert np.all(np.abs(settled / NOMINAL_RADIUS_M - 1.0) < 0.02)
    nis = run.nis
    # The sum of n consistent NIS values is chi-square with 2n dof: a 99.9 % two-sided band.
    low, high = chi2.ppf([0.0005, 0.9995], 2 * nis.size) / nis.size
    assert nis.size > 150
    assert low < nis.mean() < high


# -- consistency: Monte-Carlo NEES on the filter's own model -----------------------------------
NEES_RUNS = 200
NEES_STEPS = 40  # 2 s at 20 Hz
# A tight prior keeps the runs in the EKF's near-linear regime: the covariance arithmetic (F, G,
# Q, the update) must then be consistent. Wider radius priors make the first seconds non-linear
# (a radius error of 50 % bends the heading by ~1 rad/s) and the EKF is overconfident for a
# while. NEES mean (5 dof) at 2 s over 400 runs, EKF vs a filterpy UKF on the same model:
# radius std 5 mm, yaw std 0.1 rad: 5.6 vs 5.2; the default 15 mm, 0.3 rad: 7.0 vs 5.7 (5.1 vs
# 4.9 by 6 s). The UKF costs 5x the computation for the same errors to within 10 %.
NEAR_LINEAR_PRIOR = replace(
    FILTER, initial_position_std_m=0.01, initial_yaw_std_rad=0.05, initial_radius_std_m=0.002
)
WIDE_PRIOR = replace(FILTER, initial_position_std_m=0.02)
MAX_WIDE_PRIOR_NEES_RATIO = 1.8  # NEES mean / dof at 2 s, default prior: measured 1.57 (1.4-1.6)
MIN_TRUE_RADIUS_FRACTION = 0.3  # truth draws with a smaller (or negative) wheel are redrawn


def _wheel_schedule(k: int) -> tuple[float, float]:
    """Open-loop wheel speeds (rad/s): a left curve, then a right curve."""
    return (7.0, 10.0) if k < NEES_STEPS // 2 else (11.0, 8.0)


def _nees_run(seed: int, p: WheelEKFParams) -> tuple[float, float]:
    """(NEES of the 5-state, NEES of the pose) at the end of one seeded run whose truth follows
    the filter's model: a prior draw (physical wheels only), exact arcs, wheel noise, radius
    walk, camera noise."""
    rng = np.random.default_rng(seed)
    estimator = WheelEKF(0.0, 0.0, 0.0, p)
    mean = np.array([0.0, 0.0, 0.0, p.wheel_radius_m, p.wheel_radius_m])
    truth = rng.multivariate_normal(mean, estimator.full_covariance)
    while np.any(truth[3:] < MIN_TRUE_RADIUS_FRACTION * p.wheel_radius_m):
        truth = rng.multivariate_normal(mean, estimator.full_covariance)
    for k in range(1, NEES_STEPS + 1):
        wheels = _wheel_schedule(k)
        truth, _, _ = motion(truth, *wheels, p.axle_length_m, DT_S)
        truth[3:] += rng.normal(0.0, p.radius_walk_std_m_per_sqrt_s * math.sqrt(DT_S), 2)
        measured = np.array(wheels) + rng.normal(0.0, p.wheel_speed_std_radps, 2)
        estimator.predict(float(measured[0]), float(measured[1]), DT_S)
        if k % CAMERA_EVERY == 0:
            fix = truth[:2] + rng.normal(0.0, p.camera_std_m, 2)
            estimator.update_position(float(fix[0]), float(fix[1]))
    estimate = np.array([*estimator.pose, *estimator.radii_m])
    error = estimate - truth
    error[2] = (error[2] + math.pi) % (2.0 * math.pi) - math.pi
    full = float(error @ np.linalg.solve(estimator.full_covariance, error))
    pose = float(error[:3] @ np.linalg.solve(estimator.covariance, error[:3]))
    return full, pose


def test_covariance_is_consistent_monte_carlo_nees() -> None:
    nees = np.array([_nees_run(seed, NEAR_LINEAR_PRIOR) for seed in range(NEES_RUNS)])
    for column, dof in ((0, 5), (1, 3)):
        # The mean of n consistent NEES values is chi-square(n dof) / n: a 99.9 % band.
        low, high = chi2.ppf([0.0005, 0.9995], dof * NEES_RUNS) / NEES_RUNS
        assert low < nees[:, column].mean() < high


def test_wide_radius_prior_overconfidence_is_bounded() -> None:
    """The known EKF limitation, held to its measured size: early overconfidence with the wide
    default radius prior (see NEAR_LINEAR_PRIOR)."""
    nees = np.array([_nees_run(seed, WIDE_PRIOR) for seed in range(NEES_RUNS)])
    assert 1.0 < nees[:, 0].mean() / 5.0 < MAX_WIDE_PRIOR_NEES_RATIO


def test_motion_jacobians_match_finite_differences() -> None:
    state = np.array([0.3, -0.2, 0.7, 0.045, 0.028])
    wheels, axle, dt_s, h = np.array([6.0, 11.0]), VEHICLE.axle_length_m, DT_S, 1e-7

    def moved_by(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        return motion(x, float(w[0]), float(w[1]), axle, dt_s)[0]

    _, jacobian_f, jacobian_g = motion(state, float(wheels[0]), float(wheels[1]), axle, dt_s)
    bump_x, bump_w = np.eye(5) * h, np.eye(2) * h
    numeric_f = np.column_stack(
        [(moved_by(state + d, wheels) - moved_by(state - d, wheels)) / (2 * h) for d in bump_x]
    )
    numeric_g = np.column_stack(
        [(moved_by(state, wheels + d) - moved_by(state, wheels - d)) / (2 * h) for d in bump_w]
    )
    np.testing.assert_allclose(jacobian_f, numeric_f, atol=1e-7)
    np.testing.assert_allclose(jacobian_g, numeric_g, atol=1e-7)
    # The true robot (instantaneous motors, unequal radii) moves exactly as the model says.
    instant = replace(VEHICLE, motor_time_constant_s=0.0)
    duty_left, duty_right = wheels / VEHICLE.max_wheel_speed_radps
    start = DiffDriveState(0.3, -0.2, 0.7)
    moved = step(start, instant, float(duty_left), float(duty_right), dt_s, 0.045, 0.028)
    predicted = moved_by(state, wheels)
    np.testing.assert_allclose(predicted[:3], [moved.x_m, moved.y_m, moved.yaw_rad], atol=1e-12)


# -- delayed, out-of-order, too-old and missing fixes ------------------------------------------
ODOMETRY_STEPS = 60  # 3 s at 20 Hz


@dataclass(frozen=True)
class Scripted:
    """A seeded open-loop drive: noisy wheel speeds per step and a camera fix per step."""

    wheels_radps: np.ndarray  # (K, 2), step k covers ((k - 1) dt, k dt]
    fixes_xy: np.ndarray  # (K, 2), true position at k dt plus camera noise


def _scripted(seed: int, radius_left_m: float = NOMINAL_RADIUS_M) -> Scripted:
    rng = np.random.default_rng(seed)
    state = np.array([0.0, 0.0, 0.0, radius_left_m, NOMINAL_RADIUS_M])
    wheels, fixes = [], []
    for k in range(1, ODOMETRY_STEPS + 1):
        command = (8.0, 10.0) if (k // 20) % 2 == 0 else (10.0, 8.0)
        state, _, _ = motion(state, *command, VEHICLE.axle_length_m, DT_S)
        wheels.append(np.array(command) + rng.normal(0.0, ENCODER_STD_RADPS, 2))
        fixes.append(state[:2] + rng.normal(0.0, CAMERA_STD_M, 2))
    return Scripted(np.array(wheels), np.array(fixes))


def _replay(
    drive: Scripted, deliveries: dict[int, list[int]], params: WheelEKFParams = FILTER
) -> tuple[WheelEKF, dict[int, float]]:
    """Run the filter over the drive; after step k, deliver the fixes captured at the steps in
    deliveries[k], in that order. Returns the filter and each fix's NIS by capture step."""
    estimator = WheelEKF(0.0, 0.0, 0.0, params)
    nis: dict[int, float] = {}
    for k in range(1, ODOMETRY_STEPS + 1):
        left, right = drive.wheels_radps[k - 1]
        estimator.predict(float(left), float(right), DT_S, now_s=k * DT_S)
        for captured in deliveries.get(k, []):
            x_m, y_m = drive.fixes_xy[captured - 1]
            nis[captured] = estimator.update_position(
                float(x_m), float(y_m), capture_s=captured * DT_S
            )
    return estimator, nis


def _on_time() -> dict[int, list[int]]:
    return {k: [k] for k in range(CAMERA_EVERY, ODOMETRY_STEPS + 1, CAMERA_EVERY)}


def _assert_same(a: WheelEKF, b: WheelEKF) -> None:
    np.testing.assert_allclose([*a.pose, *a.radii_m], [*b.pose, *b.radii_m], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.full_covariance, b.full_covariance, rtol=0, atol=1e-9)


def test_late_fix_equals_on_time_fix() -> None:
    drive = _scripted(3, radius_left_m=0.036)
    reference, reference_nis = _replay(drive, _on_time())
    late = _on_time()
    late[20].remove(20)
    late[26].append(20)  # captured at 1.0 s, delivered 0.3 s late after 1.1, 1.2 and 1.3 s
    delayed, delayed_nis = _replay(drive, late)
    _assert_same(reference, delayed)
    assert delayed_nis[20] == pytest.approx(reference_nis[20], abs=1e-9)
    assert delayed.late_fixes == 1 and delayed.dropped_fixes == 0


def test_out_of_order_fixes_equal_in_order() -> None:
    drive = _scripted(4, radius_left_m=0.036)
    reference, _ = _replay(drive, _on_time())
    shuffled = _on_time()
    for k in (30, 32, 34):
        shuffled[k].remove(k)
    shuffled[36] = [34, 30, 36, 32]  # newest first, then older ones
    result, _ = _replay(drive, shuffled)
    _assert_same(reference, result)
    assert result.late_fixes == 3


def test_fix_captured_between_odometry_steps() -> None:
    """A late fix captured inside a step splits it: the same as integrating the step in two
    parts with the fix fused in between on time."""
    drive = _scripted(5)
    capture_s = 20.4 * DT_S
    on_time = WheelEKF(0.0, 0.0, 0.0, FILTER)
    late = WheelEKF(0.0, 0.0, 0.0, FILTER)
    for k in range(1, 31):
        left, right = (float(w) for w in drive.wheels_radps[k - 1])
        if k == 21:
            on_time.predict(left, right, capture_s - 20 * DT_S, now_s=capture_s)
            on_time.update_position(0.5, 0.4, capture_s=capture_s)
            on_time.predict(left, right, 21 * DT_S - capture_s, now_s=21 * DT_S)
        else:
            on_time.predict(left, right, DT_S, now_s=k * DT_S)
        late.predict(left, right, DT_S, now_s=k * DT_S)
    late.update_position(0.5, 0.4, capture_s=capture_s)
    _assert_same(on_time, late)


def test_too_old_fixes_are_dropped_and_counted() -> None:
    drive = _scripted(6)
    params = replace(FILTER, history_s=0.5)
    # No fix on time; after 2.0 s one 1.0 s late (dropped), then one 0.45 s late (fused).
    estimator, nis = _replay(drive, {40: [20, 31]}, params)
    assert estimator.dropped_fixes == 1 and estimator.late_fixes == 1
    assert math.isnan(nis[20]) and nis[31] >= 0.0
    reference, _ = _replay(drive, {31: [31]}, params)
    _assert_same(reference, estimator)
    # The history is bounded: it reaches back history_s, and not much more.
    assert (
        params.history_s - 1e-9
        <= estimator.time_s - estimator.horizon_s
        < params.history_s + DT_S + 1e-9
    )


def test_future_fix_is_fused_now_and_time_cannot_run_backwards() -> None:
    a = WheelEKF(0.0, 0.0, 0.0, FILTER)
    b = WheelEKF(0.0, 0.0, 0.0, FILTER)
    for estimator in (a, b):
        estimator.predict(10.0, 10.0, DT_S)
        estimator.predict(10.0, 10.0, DT_S)
    assert a.time_s == pytest.approx(2 * DT_S)
    a.update_position(0.03, 0.0, capture_s=a.time_s + 0.5)
    b.update_position(0.03, 0.0)
    _assert_same(a, b)
    with pytest.raises(ValueError, match="before the filter's time"):
        a.predict(10.0, 10.0, DT_S, now_s=0.0)


def test_dropouts_degrade_gracefully() -> None:
    """Faulty wheel; the camera is lost from 1.5 s to 2.5 s: the pose uncertainty grows, the
    learned radii keep dead reckoning within its stated uncertainty, and the error is small
    again soon after the fixes return."""
    drive = _scripted(7, radius_left_m=FAULT_SCALE * NOMINAL_RADIUS_M)
    truth = np.array([0.0, 0.0, 0.0, FAULT_SCALE * NOMINAL_RADIUS_M, NOMINAL_RADIUS_M])
    estimator = WheelEKF(0.0, 0.0, 0.0, FILTER)
    rng = np.random.default_rng(70)
    std_m, error_m, sigma_ratio = [], [], []
    for k in range(1, ODOMETRY_STEPS + 1):
        command = (8.0, 10.0) if (k // 20) % 2 == 0 else (10.0, 8.0)
        truth, _, _ = motion(truth, *command, VEHICLE.axle_length_m, DT_S)
        left, right = drive.wheels_radps[k - 1]
        estimator.predict(float(left), float(right), DT_S, now_s=k * DT_S)
        dropout = 30 <= k < 50
        if k % CAMERA_EVERY == 0 and not dropout:
            fix = truth[:2] + rng.normal(0.0, CAMERA_STD_M, 2)
            estimator.update_position(float(fix[0]), float(fix[1]))
        error = np.array(estimator.pose[:2]) - truth[:2]
        covariance = estimator.covariance[:2, :2]
        std_m.append(math.sqrt(np.trace(covariance)))
        error_m.append(float(np.hypot(*error)))
        sigma_ratio.append(math.sqrt(float(error @ np.linalg.solve(covariance, error))))
    std, error, ratio = np.array(std_m), np.array(error_m), np.array(sigma_ratio)
    assert std[48] > 2.0 * std[28]  # uncertainty grows while blind
    assert np.all(ratio[28:50] < 3.5)  # and covers the real error
    assert error[28:50].max() < 0.03  # learned radii: dead reckoning stays good
    assert error[55:].max() < 0.02  # and recovers once the camera is back


def test_odometry_that_no_wheel_could_give_leaves_the_radii_in_their_band() -> None:
    """Encoders say 10 rad/s on both wheels while every fix says the vehicle stands still: the
    filter explains it by ever smaller wheels. The learned radii stay within RADIUS_BAND of
    nominal (a state constraint), where wheel_setpoints = v / r stays finite and sane."""
    from agent.estimation.wheel_ekf import RADIUS_BAND

    estimator = WheelEKF(0.0, 0.0, 0.0, FILTER)
    for k in range(1, 401):  # 20 s at 20 Hz
        estimator.predict(10.0, 10.0, 0.05, now_s=0.05 * k)
        if k % 2 == 0:
            estimator.update_position(0.0, 0.0, capture_s=0.05 * k)
    low, high = (b * FILTER.wheel_radius_m for b in RADIUS_BAND)
    assert all(low - 1e-12 <= r <= high + 1e-12 for r in estimator.radii_m), estimator.radii_m
    assert min(estimator.radii_m) < 0.3 * FILTER.wheel_radius_m  # it did run down to the band

"""Pose and wheel-radius estimation from wheel odometry and delayed camera position fixes.

State ``[x_m, y_m, yaw_rad, radius_left_m, radius_right_m]``, world frame (yaw counter-clockwise
from +x, kept wrapped to [-pi, pi)). Prediction maps the measured wheel speeds to body
velocities with paper eq 1-2 using the *estimated* radii, and integrates the unicycle exactly
over the step (a circular arc). The camera measures position only. Because the motion depends
on the radii, position fixes make them observable while the vehicle drives (their sum through
the distance travelled, their difference through the turning): a systematic error such as a
wheel 1.5x larger than believed (paper Fig. 6) is learned and corrected, not only fought.

Why an EKF (filterpy.kalman.ExtendedKalmanFilter) and not a UKF: the model is smooth (trig in
yaw, bilinear in radius x wheel speed) and a 50 ms step barely bends it, so once the radii are
known to a few per cent the EKF is consistent (Monte-Carlo NEES test) and a UKF gains nothing.
While a wide radius prior is still being learned the EKF is overconfident for a few seconds
(NEES about 1.4x its dof at 2 s where a UKF is about 1.1x), yet its errors are the same to
within 10 %; a UKF costs 5x the computation per step, and the rewinding below replays up to
history_s of steps for every late fix.

Delayed and out-of-order fixes: the filter keeps a timeline of the last ``history_s`` seconds,
each odometry step and each fused fix stored with the state and covariance just before it.
A fix captured in the past is inserted at its capture time (splitting the odometry step it falls
inside), the state is restored from the snapshot there, and the timeline from that point on is
replayed with the same arithmetic. The result equals what in-order, on-time delivery would have
given. Fixes older than the timeline are dropped and counted.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from agent.estimation.kalman import _arc_motion
from messages.geometry import wrap_angle

# Process-noise floor added on each pose variance per second of prediction (m^2/s, rad^2/s):
# keeps the covariance positive definite while the wheels are still.
_Q_FLOOR_PER_S = 1e-9
# Two times closer than this (seconds) are the same instant: no odometry step is split into a
# sliver, and a fix stamped "now" by a clock with rounding error is not a late fix.
_TIME_EPS_S = 1e-9
# Position-only measurement: z = H x.
_H = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0]])
# The radii a wheel can have, as multiples of nominal: a state constraint applied by clipping
# after each step. A wheel off by more than this is broken, and the diagnosis says so from the
# bound; inside it the filter is untouched. Without it an overloaded agent's filter (64 agents
# in real time on 2 cores) learned a radius of 0.002 x nominal, and its wheel loops then asked
# for 100 rad/s.
RADIUS_BAND = (0.25, 4.0)


@dataclass(frozen=True)
class WheelEKFParams:
    """Model, noise and history parameters.

    wheel_radius_m: nominal (initial) radius of both wheels, metres.
    axle_length_m: distance between the wheel contact points (d in eq 2), metres.
    wheel_speed_std_radps: standard deviation of each measured wheel speed, rad/s, independent
    between wheels and between predictions.
    camera_std_m: standard deviation of each camera coordinate, metres.
    initial_position_std_m, initial_yaw_std_rad: initial pose uncertainty, metres and radians.
    initial_radius_std_m: initial uncertainty of each wheel radius, metres. The default is half
    the nominal radius, so a wheel 1.5x off (paper Fig. 6) is a one-sigma surprise and is learned
    within a second or two of driving; a tight prior learns it slowly and lets the vehicle
    wander meanwhile.
    radius_walk_std_m_per_sqrt_s: random-walk intensity of each radius (wear, load, slip),
    metres per sqrt(second): the radius variance grows by its square per second.
    history_s: how far back a delayed fix can still be fused, seconds (>= 0).
    """

    wheel_radius_m: float = 0.03
    axle_length_m: float = 0.15
    wheel_speed_std_radps: float = 0.05
    camera_std_m: float = 0.01
    initial_position_std_m: float = 0.05
    initial_yaw_std_rad: float = 0.3
    initial_radius_std_m: float = 0.015
    radius_walk_std_m_per_sqrt_s: float = 1e-4
    history_s: float = 1.0

    def __post_init__(self) -> None:
        positive = {
            "wheel_radius_m": self.wheel_radius_m,
            "axle_length_m": self.axle_length_m,
            "camera_std_m": self.camera_std_m,
        }
        for name, value in positive.items():
            if not value > 0.0:
                raise ValueError(f"{name} must be > 0, got {value}")
        non_negative = {
            "wheel_speed_std_radps": self.wheel_speed_std_radps,
            "initial_position_std_m": self.initial_position_std_m,
            "initial_yaw_std_rad": self.initial_yaw_std_rad,
            "initial_radius_std_m": self.initial_radius_std_m,
            "radius_walk_std_m_per_sqrt_s": self.radius_walk_std_m_per_sqrt_s,
            "history_s": self.history_s,
        }
        for name, value in non_negative.items():
            if not value >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {value}")


@dataclass(frozen=True)
class _Odometry:
    """Wheel speeds (rad/s) held over the dt_s seconds ending at end_s."""

    end_s: float
    dt_s: float
    wheel_left_radps: float
    wheel_right_radps: float

    @property
    def start_s(self) -> float:
        return self.end_s - self.dt_s


@dataclass(frozen=True)
class _Fix:
    """A camera position fix (metres, world frame) captured at capture_s."""

    capture_s: float
    x_m: float
    y_m: float


@dataclass(frozen=True)
class _Record:
    """One timeline event with the state (5,) and covariance (5, 5) just before it."""

    event: _Odometry | _Fix
    state: np.ndarray
    covariance: np.ndarray

    @property
    def start_s(self) -> float:
        """Time of the snapshot: the event's start."""
        event = self.event
        return event.start_s if isinstance(event, _Odometry) else event.capture_s

    @property
    def end_s(self) -> float:
        """Time the event is complete: fixes at or after it are fused after it."""
        event = self.event
        return event.end_s if isinstance(event, _Odometry) else event.capture_s


def motion(
    state: np.ndarray,
    wheel_left_radps: float,
    wheel_right_radps: float,
    axle_length_m: float,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One exact-arc step of the 5-state model and its Jacobians.

    state: [x_m, y_m, yaw_rad, radius_left_m, radius_right_m]; wheel speeds in rad/s.
    Returns (next state (5,) with yaw unwrapped, F = d next / d state (5, 5),
    G = d next / d (wheel_left, wheel_right) (5, 2)).
    """
    yaw, radius_left, radius_right = float(state[2]), float(state[3]), float(state[4])
    speed_mps = 0.5 * (radius_left * wheel_left_radps + radius_right * wheel_right_radps)
    turn_rate_radps = (radius_right * wheel_right_radps - radius_left * wheel_left_radps) / (
        axle_length_m
    )
    delta, d_yaw, d_body = _arc_motion(yaw, speed_mps, turn_rate_radps, dt_s)
    # d (V, omega) / d (radius_left, radius_right) and / d (wheel_left, wheel_right), eq 1-2.
    body_from_radii = np.array(
        [
            [0.5 * wheel_left_radps, 0.5 * wheel_right_radps],
            [-wheel_left_radps / axle_length_m, wheel_right_radps / axle_length_m],
        ]
    )
    body_from_wheels = np.array(
        [
            [0.5 * radius_left, 0.5 * radius_right],
            [-radius_left / axle_length_m, radius_right / axle_length_m],
        ]
    )
    next_state = np.array(state, dtype=float).reshape(5)
    next_state[:3] += delta
    jacobian_f = np.eye(5)
    jacobian_f[:3, 2] += d_yaw
    jacobian_f[:3, 3:] = d_body @ body_from_radii
    jacobian_g = np.zeros((5, 2))
    jacobian_g[:3] = d_body @ body_from_wheels
    return next_state, jacobian_f, jacobian_g


class WheelEKF:
    """EKF on [x, y, yaw, radius_left, radius_right] fusing wheel speeds and camera positions.

    The filter keeps its own clock, time_s (seconds, the caller's epoch), starting at start_s
    and moved by predict. Camera fixes carry their capture time on that clock.
    """

    def __init__(
        self, x_m: float, y_m: float, yaw_rad: float, params: WheelEKFParams, start_s: float = 0.0
    ) -> None:
        self._params = params
        self._ekf = ExtendedKalmanFilter(dim_x=5, dim_z=2)
        r0 = params.wheel_radius_m
        self._ekf.x = np.array([[x_m], [y_m], [wrap_angle(yaw_rad)], [r0], [r0]])
        self._ekf.P = np.diag(
            [
                params.initial_position_std_m**2,
                params.initial_position_std_m**2,
                params.initial_yaw_std_rad**2,
                params.initial_radius_std_m**2,
                params.initial_radius_std_m**2,
            ]
        )
        self._ekf.R = np.eye(2) * params.camera_std_m**2
        self._time_s = float(start_s)
        self._timeline: deque[_Record] = deque()
        self._dropped_fixes = 0
        self._late_fixes = 0

    # -- public surface ------------------------------------------------------------------------
    def predict(
        self,
        wheel_left_radps: float,
        wheel_right_radps: float,
        dt_s: float,
        now_s: float | None = None,
    ) -> None:
        """Propagate over dt_s seconds with measured wheel speeds (rad/s) held over the step.

        now_s: the time at the end of the step (seconds); default time_s + dt_s. Passing the
        stamp keeps the clock free of summed rounding. It must not be before time_s
        (ValueError). dt_s <= 0 integrates nothing (the clock still moves to now_s).
        """
        end_s = self._time_s + max(dt_s, 0.0) if now_s is None else float(now_s)
        if end_s < self._time_s - _TIME_EPS_S:
            raise ValueError(f"now_s ({end_s}) is before the filter's time ({self._time_s})")
        if dt_s > 0.0:
            self._apply(_Odometry(end_s, dt_s, wheel_left_radps, wheel_right_radps))
        self._time_s = max(self._time_s, end_s)
        self._forget_old()

    def update_position(self, x_m: float, y_m: float, capture_s: float | None = None) -> float:
        """Fuse a camera position fix (metres, world frame) captured at capture_s (seconds).

        capture_s None means now. A fix from the past is fused at its capture time and the
        stored odometry replayed to now; one from the future (the camera's clock ahead of the
        odometry's) is fused now. Returns the innovation's NIS (chi-square with 2 degrees of
        freedom when the filter is consistent), or NaN for a fix older than horizon_s, which
        is dropped and counted in dropped_fixes.
        """
        capture = self._time_s if capture_s is None else min(float(capture_s), self._time_s)
        if capture < self.horizon_s - _TIME_EPS_S:
            self._dropped_fixes += 1
            return math.nan
        fix = _Fix(capture, x_m, y_m)
        index = self._insertion_index(capture)
        if index == len(self._timeline):
            return self._apply(fix)
        self._late_fixes += 1
        return self._rewind_and_replay(index, fix)

    @property
    def time_s(self) -> float:
        """The filter's clock: the end of the last prediction, seconds."""
        return self._time_s

    @property
    def horizon_s(self) -> float:
        """The oldest capture time a fix can still be fused at, seconds."""
        return self._timeline[0].start_s if self._timeline else self._time_s

    @property
    def dropped_fixes(self) -> int:
        """Fixes dropped because they were captured before horizon_s."""
        return self._dropped_fixes

    @property
    def late_fixes(self) -> int:
        """Fixes fused in the past by rewinding and replaying."""
        return self._late_fixes

    @property
    def pose(self) -> tuple[float, float, float]:
        """Estimated (x_m, y_m, yaw_rad), yaw wrapped to [-pi, pi)."""
        x = self._ekf.x
        return float(x[0, 0]), float(x[1, 0]), wrap_angle(float(x[2, 0]))

    @property
    def radii_m(self) -> tuple[float, float]:
        """Estimated effective wheel radii (left, right), metres."""
        x = self._ekf.x
        return float(x[3, 0]), float(x[4, 0])

    @property
    def covariance(self) -> np.ndarray:
        """3x3 covariance of [x_m, y_m, yaw_rad] (a copy)."""
        return np.array(self._ekf.P[:3, :3], dtype=float, copy=True)

    @property
    def full_covariance(self) -> np.ndarray:
        """5x5 covariance of [x_m, y_m, yaw_rad, radius_left_m, radius_right_m] (a copy)."""
        return np.array(self._ekf.P, dtype=float, copy=True)

    def relocalise(self, x_m: float, y_m: float, position_std_m: float) -> None:
        """Put the position at (x_m, y_m) with a fresh position uncertainty, keeping the
        heading and the learned radii (a kidnap moves the vehicle, not its wheels); the
        history is dropped, as no earlier fix is consistent with the new position."""
        ekf = self._ekf
        ekf.x[0, 0], ekf.x[1, 0] = x_m, y_m
        ekf.P[0:2, :] = 0.0
        ekf.P[:, 0:2] = 0.0
        ekf.P[0, 0] = ekf.P[1, 1] = position_std_m**2
        self._timeline.clear()

    # -- filter steps --------------------------------------------------------------------------
    def _apply(self, event: _Odometry | _Fix) -> float:
        """Record the event with the state before it, then run it; NIS for a fix, else NaN."""
        ekf = self._ekf
        self._timeline.append(_Record(event, ekf.x.copy(), ekf.P.copy()))
        if isinstance(event, _Odometry):
            self._predict_step(event)
            return math.nan
        return self._update_step(event)

    def _predict_step(self, odometry: _Odometry) -> None:
        """EKF prediction: F from the motion's Jacobian, Q from wheel noise and radius walk."""
        ekf, p, dt_s = self._ekf, self._params, odometry.dt_s
        next_state, jacobian_f, jacobian_g = motion(
            ekf.x[:, 0],
            odometry.wheel_left_radps,
            odometry.wheel_right_radps,
            p.axle_length_m,
            dt_s,
        )
        q = p.wheel_speed_std_radps**2 * (jacobian_g @ jacobian_g.T)
        walk_variance = p.radius_walk_std_m_per_sqrt_s**2 * dt_s
        q += np.diag([_Q_FLOOR_PER_S * dt_s] * 3 + [walk_variance] * 2)
        ekf.F = jacobian_f
        ekf.Q = q
        next_state[2] = wrap_angle(float(next_state[2]))
        ekf.x = next_state.reshape(5, 1)
        ekf.P = jacobian_f @ ekf.P @ jacobian_f.T + q
        ekf.x_prior = ekf.x.copy()
        ekf.P_prior = ekf.P.copy()

    def _update_step(self, fix: _Fix) -> float:
        """EKF update with a position fix (Joseph form, in filterpy); returns the NIS."""
        ekf = self._ekf
        z = np.array([[fix.x_m], [fix.y_m]])
        ekf.update(z, HJacobian=lambda _x: _H, Hx=lambda x: _H @ x)
        ekf.x[2, 0] = wrap_angle(float(ekf.x[2, 0]))
        low, high = (b * self._params.wheel_radius_m for b in RADIUS_BAND)
        ekf.x[3:, 0] = np.clip(ekf.x[3:, 0], low, high)
        innovation = np.asarray(ekf.y).reshape(2)
        return float(innovation @ np.asarray(ekf.SI) @ innovation)

    # -- history -------------------------------------------------------------------------------
    def _insertion_index(self, capture_s: float) -> int:
        """Index in the timeline before which a fix captured at capture_s belongs: after every
        event complete by then (fixes at the same instant keep their arrival order)."""
        index = len(self._timeline)
        while index > 0 and self._timeline[index - 1].end_s > capture_s + _TIME_EPS_S:
            index -= 1
        return index

    def _rewind_and_replay(self, index: int, fix: _Fix) -> float:
        """Restore the snapshot at timeline[index], fuse the fix there (splitting an odometry
        step it falls inside) and replay the later events; returns the fix's NIS."""
        later = [self._timeline.pop() for _ in range(len(self._timeline) - index)][::-1]
        first = later[0]
        self._ekf.x = first.state.copy()
        self._ekf.P = first.covariance.copy()
        events: list[_Odometry | _Fix] = [record.event for record in later]
        head = events[0]
        if isinstance(head, _Odometry) and head.start_s < fix.capture_s - _TIME_EPS_S:
            before = _Odometry(
                fix.capture_s,
                fix.capture_s - head.start_s,
                head.wheel_left_radps,
                head.wheel_right_radps,
            )
            after = _Odometry(
                head.end_s,
                head.end_s - fix.capture_s,
                head.wheel_left_radps,
                head.wheel_right_radps,
            )
            self._apply(before)
            events[0] = after
        nis = self._apply(fix)
        for event in events:
            self._apply(event)
        return nis

    def _forget_old(self) -> None:
        """Drop events no longer needed to rewind history_s seconds back from time_s."""
        cutoff_s = self._time_s - self._params.history_s
        timeline = self._timeline
        while len(timeline) > 1 and timeline[1].start_s <= cutoff_s + _TIME_EPS_S:
            timeline.popleft()

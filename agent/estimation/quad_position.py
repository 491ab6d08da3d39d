"""Position, velocity and accelerometer bias of a quadrotor: a linear Kalman filter (filterpy)
fusing the world-frame accelerometer with delayed camera fixes and barometer altitudes.

State x = [p (3), v (3), b (3)], world ENU: position m, velocity m/s, accelerometer bias m/s^2
(the bias as seen in world axes; constant while the yaw is). The control input is the measured
acceleration u = R f - g e_z (specific force rotated to world, minus gravity); the true
acceleration is u - b. Over a step dt with u held:

    p <- p + v dt + (u - b) dt^2 / 2,   v <- v + (u - b) dt,   b <- b

with the accelerometer's white noise q_a (m^2/s^3) entering p, v as continuous white
acceleration (Q_pv = q_a [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis) and the bias as a random
walk (q_b dt). The camera measures p; the barometer measures p_z. The bias is observable
because the camera pins p: a bias makes the predicted position drift as b t^2 / 2.

Why a linear KF: with the attitude taken from the attitude filter (agent/estimation/
quad_attitude.py) the model above is exactly linear; the attitude error enters u as an error
of size |f| * (tilt error), which the bias state absorbs while it is steady.

Delayed fixes follow agent/estimation/wheel_ekf.py: a timeline of the last history_s seconds
holds each IMU step and each fused measurement with the state and covariance just before it;
a fix captured in the past is inserted at its capture time (splitting the IMU step it falls
inside), the snapshot there restored and the later events replayed with the same arithmetic,
which equals on-time delivery. Older fixes are dropped and counted.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from filterpy.kalman import KalmanFilter

_TIME_EPS_S = 1e-9
_H_POSITION = np.hstack([np.eye(3), np.zeros((3, 6))])
_H_ALTITUDE = np.zeros((1, 9))
_H_ALTITUDE[0, 2] = 1.0


@dataclass(frozen=True)
class QuadPositionParams:
    """Noise, prior and history parameters.

    accel_noise_mps2_per_sqrt_hz: white-noise density of the rotated accelerometer, m/s^2/
    sqrt(Hz): q_a is its square.
    accel_bias_walk_mps2_per_sqrt_s: bias random-walk intensity, m/s^2/sqrt(s): q_b its square.
    The filter tells a bias from noise at frequencies below sqrt(q_b / q_a) (where the bias's
    spectrum q_b / w^2 crosses the noise's q_a): the defaults put it at 1 rad/s, so a bias is
    learned in seconds and the slowly varying acceleration error of the attitude estimate
    (g times its tilt error, e.g. while turning) is tracked as bias too. (With 0.3 and 0.01 a
    bias took ~30 s to learn, and the RMS position error on a flown circle was 10 mm instead of
    6 mm; tests/agent/test_quad_estimator.py.)
    camera_std_m: std of each camera coordinate, m. barometer_std_m: std of an altitude, m.
    initial_position_std_m, initial_velocity_std_mps, initial_bias_std_mps2: prior stds.
    history_s: how far back a delayed fix can still be fused, s (>= 0).
    """

    accel_noise_mps2_per_sqrt_hz: float = 0.05
    accel_bias_walk_mps2_per_sqrt_s: float = 0.05
    camera_std_m: float = 0.01
    barometer_std_m: float = 0.1
    initial_position_std_m: float = 0.1
    initial_velocity_std_mps: float = 0.1
    initial_bias_std_mps2: float = 0.3
    history_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("camera_std_m", "barometer_std_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in (
            "accel_noise_mps2_per_sqrt_hz",
            "accel_bias_walk_mps2_per_sqrt_s",
            "initial_position_std_m",
            "initial_velocity_std_mps",
            "initial_bias_std_mps2",
            "history_s",
        ):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class _Imu:
    """World acceleration u (3,), m/s^2, held over the dt_s seconds ending at end_s."""

    end_s: float
    dt_s: float
    acceleration_mps2: tuple[float, float, float]

    @property
    def start_s(self) -> float:
        return self.end_s - self.dt_s


@dataclass(frozen=True)
class _Measurement:
    """A camera position (3 values) or a barometer altitude (1 value) captured at capture_s."""

    capture_s: float
    values_m: tuple[float, ...]


@dataclass(frozen=True)
class _Record:
    event: _Imu | _Measurement
    state: np.ndarray
    covariance: np.ndarray

    @property
    def start_s(self) -> float:
        e = self.event
        return e.start_s if isinstance(e, _Imu) else e.capture_s

    @property
    def end_s(self) -> float:
        e = self.event
        return e.end_s if isinstance(e, _Imu) else e.capture_s


@lru_cache(maxsize=64)
def transition(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """F (9, 9) and B (9, 3) of the step of length dt_s (module docstring); read-only, cached
    (an IMU at a fixed rate repeats one dt)."""
    i3 = np.eye(3)
    f = np.eye(9)
    f[0:3, 3:6] = dt_s * i3
    f[0:3, 6:9] = -0.5 * dt_s**2 * i3
    f[3:6, 6:9] = -dt_s * i3
    b = np.zeros((9, 3))
    b[0:3] = 0.5 * dt_s**2 * i3
    b[3:6] = dt_s * i3
    f.setflags(write=False)
    b.setflags(write=False)
    return f, b


@lru_cache(maxsize=64)
def process_noise(params: QuadPositionParams, dt_s: float) -> np.ndarray:
    """Q (9, 9) of a step of length dt_s: continuous white acceleration and bias walk;
    read-only, cached."""
    qa = params.accel_noise_mps2_per_sqrt_hz**2
    qb = params.accel_bias_walk_mps2_per_sqrt_s**2
    q = np.zeros((9, 9))
    i3 = np.eye(3)
    q[0:3, 0:3] = qa * dt_s**3 / 3.0 * i3
    q[0:3, 3:6] = q[3:6, 0:3] = qa * dt_s**2 / 2.0 * i3
    q[3:6, 3:6] = qa * dt_s * i3
    q[6:9, 6:9] = qb * dt_s * i3
    q.setflags(write=False)
    return q


class QuadPositionFilter:
    """The 9-state filter; its clock time_s starts at start_s and is moved by predict."""

    def __init__(
        self,
        position_m: tuple[float, float, float],
        params: QuadPositionParams,
        start_s: float = 0.0,
    ) -> None:
        self._params = params
        kf = KalmanFilter(dim_x=9, dim_z=3, dim_u=3)
        kf.x = np.concatenate([np.asarray(position_m, dtype=float), np.zeros(6)]).reshape(9, 1)
        kf.P = np.diag(
            [params.initial_position_std_m**2] * 3
            + [params.initial_velocity_std_mps**2] * 3
            + [params.initial_bias_std_mps2**2] * 3
        )
        self._kf = kf
        self._time_s = float(start_s)
        self._timeline: deque[_Record] = deque()
        self._dropped = 0
        self._late = 0

    # -- public surface ------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._time_s

    @property
    def horizon_s(self) -> float:
        """The oldest capture time a fix can still be fused at, s."""
        return self._timeline[0].start_s if self._timeline else self._time_s

    @property
    def dropped_fixes(self) -> int:
        return self._dropped

    @property
    def late_fixes(self) -> int:
        return self._late

    @property
    def state(self) -> np.ndarray:
        """[p, v, b] (9,), a copy."""
        return np.array(self._kf.x[:, 0], dtype=float)

    @property
    def covariance(self) -> np.ndarray:
        """P (9, 9), a copy."""
        return np.array(self._kf.P, dtype=float)

    def predict(
        self, acceleration_mps2: np.ndarray, dt_s: float, now_s: float | None = None
    ) -> None:
        """Propagate dt_s seconds with the measured world acceleration u (3,) m/s^2 held.

        now_s: the time at the end of the step (default time_s + dt_s); not before time_s.
        """
        end_s = self._time_s + max(dt_s, 0.0) if now_s is None else float(now_s)
        if end_s < self._time_s - _TIME_EPS_S:
            raise ValueError(f"now_s ({end_s}) is before the filter's time ({self._time_s})")
        if dt_s > 0.0:
            u = tuple(float(a) for a in np.asarray(acceleration_mps2).reshape(3))
            self._apply(_Imu(end_s, dt_s, (u[0], u[1], u[2])))
        self._time_s = max(self._time_s, end_s)
        self._forget_old()

    def update_position(self, position_m: np.ndarray, capture_s: float | None = None) -> float:
        """Fuse a camera position (3,) m captured at capture_s (None: now). Returns the NIS
        (chi-square, 3 dof), or NaN for a fix older than horizon_s (dropped and counted)."""
        values = tuple(float(v) for v in np.asarray(position_m).reshape(3))
        return self._insert(values, capture_s)

    def update_altitude(self, altitude_m: float, capture_s: float | None = None) -> float:
        """Fuse a barometer altitude (m, world z) captured at capture_s; NIS (1 dof) or NaN."""
        return self._insert((float(altitude_m),), capture_s)

    # -- filter steps --------------------------------------------------------------------------
    def _insert(self, values: tuple[float, ...], capture_s: float | None) -> float:
        capture = self._time_s if capture_s is None else min(float(capture_s), self._time_s)
        if capture < self.horizon_s - _TIME_EPS_S:
            self._dropped += 1
            return math.nan
        measurement = _Measurement(capture, values)
        index = len(self._timeline)
        while index > 0 and self._timeline[index - 1].end_s > capture + _TIME_EPS_S:
            index -= 1
        if index == len(self._timeline):
            return self._apply(measurement)
        self._late += 1
        return self._rewind_and_replay(index, measurement)

    def _apply(self, event: _Imu | _Measurement) -> float:
        kf = self._kf
        self._timeline.append(_Record(event, kf.x.copy(), kf.P.copy()))
        if isinstance(event, _Imu):
            f, b = transition(event.dt_s)
            u = np.array(event.acceleration_mps2).reshape(3, 1)
            kf.predict(u=u, B=b, F=f, Q=process_noise(self._params, event.dt_s))
            return math.nan
        p = self._params
        if len(event.values_m) == 3:
            h, r = _H_POSITION, np.eye(3) * p.camera_std_m**2
        else:
            h, r = _H_ALTITUDE, np.array([[p.barometer_std_m**2]])
        kf.update(np.array(event.values_m).reshape(-1, 1), R=r, H=h)
        innovation = np.asarray(kf.y).reshape(-1)
        return float(innovation @ np.asarray(kf.SI) @ innovation)

    def _rewind_and_replay(self, index: int, measurement: _Measurement) -> float:
        later = [self._timeline.pop() for _ in range(len(self._timeline) - index)][::-1]
        self._kf.x = later[0].state.copy()
        self._kf.P = later[0].covariance.copy()
        events: list[_Imu | _Measurement] = [record.event for record in later]
        head = events[0]
        if isinstance(head, _Imu) and head.start_s < measurement.capture_s - _TIME_EPS_S:
            capture = measurement.capture_s
            self._apply(_Imu(capture, capture - head.start_s, head.acceleration_mps2))
            events[0] = _Imu(head.end_s, head.end_s - capture, head.acceleration_mps2)
        nis = self._apply(measurement)
        for event in events:
            self._apply(event)
        return nis

    def _forget_old(self) -> None:
        cutoff_s = self._time_s - self._params.history_s
        timeline = self._timeline
        while len(timeline) > 1 and timeline[1].start_s <= cutoff_s + _TIME_EPS_S:
            timeline.popleft()

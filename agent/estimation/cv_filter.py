"""The constant-velocity Kalman filter of one target (filterpy.kalman.KalmanFilter).

State x = [x_m, vx_mps, y_m, vy_mps] (world frame); measurement z = [x_m, y_m]
(H = [[1, 0, 0, 0], [0, 0, 1, 0]]), noise R = sigma^2 I from each sighting's noise_std_m.
Motion over dt: F = blockdiag([[1, dt], [0, 1]]) per axis, process noise from white
acceleration of spectral density q (m^2/s^3) per axis:
Q = q blockdiag([[dt^3/3, dt^2/2], [dt^2/2, dt]]) (filterpy.common.Q_continuous_white_noise).

The filter is linear, so the KF is exact (no EKF/UKF needed). dt comes from the sightings'
stamps, never from a clock: the filter is predicted to each sighting's own time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class FilterState:
    """A filter's estimate at stamp_s: x (4,) and P (4, 4), order [x, vx, y, vy]."""

    stamp_s: float
    x: np.ndarray
    P: np.ndarray


def transition(dt_s: float) -> np.ndarray:
    """F over dt_s seconds."""
    block = np.array([[1.0, dt_s], [0.0, 1.0]])
    return np.kron(np.eye(2), block)


def process_noise(dt_s: float, accel_psd_m2ps3: float) -> np.ndarray:
    """Q over dt_s for white acceleration of spectral density accel_psd_m2ps3 per axis."""
    if dt_s <= 0.0:
        return np.zeros((4, 4))
    return np.asarray(
        Q_continuous_white_noise(dim=2, dt=dt_s, spectral_density=accel_psd_m2ps3, block_size=2)
    )


def initial_state(
    x_m: float, y_m: float, stamp_s: float, noise_std_m: float, speed_std_mps: float
) -> FilterState:
    """From one fix: position at the fix (variance noise^2), velocity 0 (variance speed_std^2)."""
    x = np.array([x_m, 0.0, y_m, 0.0])
    P = np.diag([noise_std_m**2, speed_std_mps**2, noise_std_m**2, speed_std_mps**2])
    return FilterState(stamp_s, x, P)


def make_filter() -> KalmanFilter:
    """A 4-state, 2-measurement filterpy KalmanFilter with H set."""
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.H = H.copy()
    return kf


def predict(state: FilterState, stamp_s: float, accel_psd_m2ps3: float) -> FilterState:
    """The estimate predicted to stamp_s (>= state.stamp_s), without a measurement."""
    dt = max(stamp_s - state.stamp_s, 0.0)
    F = transition(dt)
    x = F @ state.x
    P = F @ state.P @ F.T + process_noise(dt, accel_psd_m2ps3)
    return FilterState(stamp_s, x, P)


def update(
    kf: KalmanFilter,
    state: FilterState,
    z_xy: tuple[float, float],
    noise_std_m: float,
    stamp_s: float,
    accel_psd_m2ps3: float,
) -> tuple[FilterState, float]:
    """Predict to stamp_s and update with the fix z_xy; returns the new state and the
    normalised innovation squared NIS = y^T S^-1 y (chi-square, 2 dof, if consistent)."""
    dt = max(stamp_s - state.stamp_s, 0.0)
    kf.x = state.x.copy()
    kf.P = state.P.copy()
    kf.predict(F=transition(dt), Q=process_noise(dt, accel_psd_m2ps3))
    kf.update(np.asarray(z_xy, dtype=float), R=np.eye(2) * noise_std_m**2)
    nis = float(kf.y @ np.linalg.solve(kf.S, kf.y))
    return FilterState(stamp_s, kf.x.copy(), kf.P.copy()), nis


def mahalanobis_sq(state: FilterState, z_xy: tuple[float, float], noise_std_m: float) -> float:
    """d^2 = y^T S^-1 y of a fix against an estimate already predicted to the fix's time."""
    y = np.asarray(z_xy, dtype=float) - H @ state.x
    S = H @ state.P @ H.T + np.eye(2) * noise_std_m**2
    return float(y @ np.linalg.solve(S, y))

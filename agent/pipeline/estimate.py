"""Estimate stage: the pose and wheel radii from wheel odometry and delayed camera fixes.

Each Sensors reading predicts the WheelEKF to its stamp with the measured wheel speeds (held
still when the encoders gave nothing: the uncertainty still grows); the camera fixes captured
up to that stamp are then fused at their capture time. A fix whose normalised innovation
squared NIS = nu^T S^-1 nu (nu the position innovation, S = P_xy + sigma_camera^2 I) exceeds
RELOCALISE_NIS is not fused: the vehicle was moved (kidnapped) or the prior was wrong, so the
position restarts at the fix rather than the radii bending to explain the jump.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from agent.estimation.wheel_ekf import WheelEKF, WheelEKFParams
from agent.pipeline import NS
from messages.scenario import VehicleParams
from messages.sim import CameraFrame, Sensors

RELOCALISE_NIS = 400.0  # a camera fix this inconsistent restarts the filter at the fix
RADIUS_CONFIDENT = 0.02  # a learned radius is judged once its std is below 2 % of nominal
FIRST_DT_S = 0.05  # the tick length assumed until two readings have given the real one


@dataclass(frozen=True, order=True)
class Fix:
    """A camera position fix of this vehicle: capture time (ns), world-frame position (m)."""

    capture_ns: int
    x_m: float
    y_m: float


def ekf_params(
    vehicle: VehicleParams, wheel_speed_std_radps: float, camera_std_m: float
) -> WheelEKFParams:
    """The filter's model (the vehicle's nominal wheels) and the noise it assumes."""
    return WheelEKFParams(
        wheel_radius_m=vehicle.wheel_radius_m,
        axle_length_m=vehicle.axle_length_m,
        wheel_speed_std_radps=wheel_speed_std_radps,
        camera_std_m=camera_std_m,
    )


def own_fixes(frame: CameraFrame, vehicle_id: int) -> list[Fix]:
    """The frame's fixes of this vehicle."""
    me = str(vehicle_id)
    return [
        Fix(frame.capture_ns, fix.x_m, fix.y_m)
        for fix in frame.fixes
        if fix.object_kind == "vehicle" and fix.object_id == me
    ]


@dataclass(frozen=True)
class EstimateInput:
    """One Sensors reading's odometry: stamp (ns), measured wheel speeds (left, right; rad/s),
    and whether the encoders gave them (False: no odometry this tick)."""

    stamp_ns: int
    wheel_radps: tuple[float, float]
    encoders_valid: bool

    @classmethod
    def of(cls, reading: Sensors) -> EstimateInput:
        wheels_radps = (reading.wheel_left_radps, reading.wheel_right_radps)
        return cls(reading.header.stamp_ns, wheels_radps, reading.encoders_valid)


@dataclass(frozen=True)
class Estimate:
    """The estimate after one reading.

    x_m, y_m, yaw_rad: pose, world frame (yaw CCW from +x). speed_mps: body speed from the
    measured wheel speeds and the learned radii, v = (r_l w_l + r_r w_r) / 2. dt_s: the tick
    length (s). nis: of the newest camera fix applied this tick (None: none). radius_ratios:
    learned radius / nominal per wheel (left, right), None until its std is below
    RADIUS_CONFIDENT of nominal. radii_m: the learned radii (left, right), metres.
    """

    stamp_ns: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    dt_s: float
    nis: float | None
    radius_ratios: tuple[float | None, float | None]
    radii_m: tuple[float, float]

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x_m, self.y_m, self.yaw_rad)

    @property
    def velocity_xy_mps(self) -> tuple[float, float]:
        """World-frame velocity, speed * (cos yaw, sin yaw), m/s."""
        return (self.speed_mps * math.cos(self.yaw_rad), self.speed_mps * math.sin(self.yaw_rad))


class Estimation:
    """The stage's state: the filter, the fixes waiting for their reading, the odometer."""

    def __init__(self, start_pose: tuple[float, float, float], params: WheelEKFParams) -> None:
        self.params = params
        self.ekf = WheelEKF(*start_pose, params)
        self.relocalisations = 0
        self.distance_travelled_m = 0.0
        self.last_stamp_ns: int | None = None  # of the newest reading
        self._fixes: list[Fix] = []
        self._dt_s = FIRST_DT_S

    @property
    def position_xy(self) -> tuple[float, float]:
        x, y, _ = self.ekf.pose
        return (x, y)

    def add_fixes(self, fixes: Iterable[Fix]) -> None:
        """Keep camera fixes until a reading reaches their capture time."""
        self._fixes.extend(fixes)

    def step(self, inp: EstimateInput) -> Estimate:
        """Predict to the reading's stamp, then fuse the fixes that are due (maybe late)."""
        stamp = inp.stamp_ns
        if self.last_stamp_ns is not None and stamp > self.last_stamp_ns:
            self._predict(inp, (stamp - self.last_stamp_ns) / NS)
        if self.last_stamp_ns is None or stamp > self.last_stamp_ns:
            self.last_stamp_ns = stamp
        due = sorted(f for f in self._fixes if f.capture_ns <= stamp)
        self._fixes = [f for f in self._fixes if f.capture_ns > stamp]
        nis: float | None = None
        for fix in due:
            if self.innovation_nis(fix.x_m, fix.y_m) > RELOCALISE_NIS:
                nis = self.innovation_nis(fix.x_m, fix.y_m)
                self.relocalisations += 1  # restart at the fix, keep heading and radii
                self.ekf.relocalise(fix.x_m, fix.y_m, 3.0 * self.params.camera_std_m)
                continue
            nis = self.ekf.update_position(fix.x_m, fix.y_m, capture_s=fix.capture_ns / NS)
        x, y, yaw = self.ekf.pose
        radii = self.ekf.radii_m
        wheels = inp.wheel_radps if inp.encoders_valid else (0.0, 0.0)
        return Estimate(
            stamp_ns=stamp,
            x_m=x,
            y_m=y,
            yaw_rad=yaw,
            speed_mps=0.5 * (radii[0] * wheels[0] + radii[1] * wheels[1]),
            dt_s=self._dt_s,
            nis=nis,
            radius_ratios=self.radius_ratios(),
            radii_m=radii,
        )

    def _predict(self, inp: EstimateInput, dt_s: float) -> None:
        self._dt_s = dt_s
        before = self.ekf.pose
        now_s = inp.stamp_ns / NS
        if inp.encoders_valid:
            self.ekf.predict(*inp.wheel_radps, dt_s, now_s=now_s)
        else:  # no odometry: hold the pose (the filter's uncertainty still grows)
            self.ekf.predict(0.0, 0.0, dt_s, now_s=now_s)
        after = self.ekf.pose
        self.distance_travelled_m += math.hypot(after[0] - before[0], after[1] - before[1])

    def innovation_nis(self, x_m: float, y_m: float) -> float:
        """NIS a fix at (x_m, y_m) would have, before it is fused."""
        x, y, _ = self.ekf.pose
        innovation = np.array([x_m - x, y_m - y])
        s = self.ekf.covariance[:2, :2] + np.eye(2) * self.params.camera_std_m**2
        return float(innovation @ np.linalg.solve(s, innovation))

    def radius_ratios(self) -> tuple[float | None, float | None]:
        """Learned radius / nominal per wheel, once the estimate is confident enough to judge."""
        nominal = self.params.wheel_radius_m
        variance = np.diag(self.ekf.full_covariance)[3:]
        left, right = (
            r / nominal if math.sqrt(v) < RADIUS_CONFIDENT * nominal else None
            for r, v in zip(self.ekf.radii_m, variance, strict=True)
        )
        return left, right

"""Onboard self-diagnosis of a quadrotor (paper section V, issue 9 item 7): detectors for the
rotors, the IMU, the barometer, the battery, the wind and the camera, through the escalation
of agent/health/escalation.py (debounce, hold, latch critical).

=======================  =========  ===========================================================
rotor_dead_<i>           critical   effectiveness of rotor i below dead_eta (agent/health/
                                    rotors.py) for dead_confirm_s: the vehicle cannot hover on
                                    four rotors; the agent descends on the two that balance
rotor_weak_<i>           degraded   effectiveness below weak_eta for confirm_s (the cascade's
                                    integrators make up for it while the rotor has headroom)
imu_accel_bias           degraded   the learned accelerometer bias (body axes) exceeds
                                    accel_bias_max_mps2
imu_gyro_bias            degraded   the same for the gyro bias (gyro_shift_radps, gyro_bias_max)
gyro_noisy               degraded   gyro white-noise std (from second differences) above
                                    gyro_noise_max_radps
baro_inconsistent        degraded   barometer minus estimated altitude, low-passed over
                                    baro_time_constant_s, its change since take-off beyond
                                    baro_residual_max_m (or 4 sigma of the drift's)
battery_sag              degraded   internal resistance from the voltage under load above
                                    sag_resistance_factor x nominal
battery_low / _critical  deg./crit. charge below battery_low / battery_critical fraction
wind_disturbance         degraded   the wind from the velocity loop's steady force and the
                                    model's drag above wind_max_mps (with drag in the model)
camera_stale             degraded   no camera fix for camera_timeout_s
=======================  =========  ===========================================================

Why these thresholds (the sim's defaults, sim/vehicles/quad_sensors.py): turn-on biases are
N(0, 0.05 m/s^2) and N(0, 0.01 rad/s) per axis, so a magnitude above 0.25 m/s^2 or 0.05 rad/s
(5 sigma) is never a healthy IMU. The position filter's accelerometer bias also absorbs tilt
errors and re-learns after each yaw (it is held in world axes), so its healthy excursions reach
0.16 m/s^2 on the 3D city (measured): the bound is 0.3 m/s^2, and a smaller step is learned
(the IMU-bias experiment) but not reported. The gyro bias (the Mahony filter's integral, body
axes) moves only by its random walk (1e-4 rad/s/sqrt(s): 1e-3 over 100 s) once settled, so a
shift of 0.01 rad/s after settle_s of flight is a step (the issue's 0.02 rad/s). Except for
a second or so: in the turns of a patrol loop (surveillance3d, seed 6) the integral of a
healthy vehicle swung to 0.013 rad/s from its reference and back, above 0.01 for at most
1.5 s each time (sampled every 0.5 s), while a step's learned bias stays. So imu_gyro_bias is
confirmed after gyro_confirm_s = 3 s, twice that, not confirm_s. The gyro's
white noise is 1.4e-3 rad/s per 250 Hz sample; 0.01 is 7 times that. The barometer reads
the altitude plus a drift, a Gauss-Markov process of 0.5 m stationary std and T = 300 s
correlation time: its offset at take-off is anything within about 1 m, so it is taken as the
datum on the ground (the filtered residual there), as an autopilot zeroes its barometer at
arming, and only its change since is judged. That change has std 0.5 sqrt(2 (1 - e^(-t/T)))
after t s of flight (0.1 m after 6 s, 0.18 m after 20 s, 0.3 m after 60 s), so the bound is
0.5 m or 4 of those sigma, whichever is larger: the baro_drift fault (0.3 m/s) passes it ~2 s
after it starts. Judged against 0.5 m from the sensor's own zero, 1 healthy vehicle in 3 was
reported (unknown_tower: -0.55 m at 21 s, with the estimate on the true height).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from agent.health.escalation import Condition, Diagnosis, Escalation
from agent.health.rotors import RotorEffectiveness
from messages.scenario import QuadrotorSpec
from messages.sim import ImuSample


@dataclass(frozen=True)
class QuadDiagnosisParams:
    """Thresholds (see the module docstring for why); times in s."""

    confirm_s: float = 0.5
    clear_s: float = 2.0
    dead_eta: float = 0.3
    dead_confirm_s: float = 0.008
    weak_eta: float = 0.8
    settle_s: float = 5.0
    accel_bias_max_mps2: float = 0.3
    gyro_shift_radps: float = 0.01
    gyro_confirm_s: float = 3.0
    gyro_bias_max_radps: float = 0.05
    gyro_noise_max_radps: float = 0.01
    gyro_noise_window: int = 125
    gyro_noise_every: int = 25
    baro_time_constant_s: float = 1.0
    baro_residual_max_m: float = 0.5
    baro_drift_std_m: float = 0.5
    baro_drift_time_constant_s: float = 300.0
    sag_resistance_factor: float = 3.0
    battery_low_fraction: float = 0.2
    battery_critical_fraction: float = 0.1
    wind_max_mps: float = 3.0
    camera_timeout_s: float = 1.0


@dataclass(frozen=True)
class QuadObservation:
    """One control tick of a quadrotor, as its agent knows it.

    now_s: sensor time, s. airborne: flying (the rotor and wind detectors run only then).
    imu: the tick's samples. command_radps: (4,) rotor speeds commanded over those samples.
    gyro_bias_radps (body), accel_bias_body_mps2: the estimator's learned biases.
    accel_bias_world_mps2: the position filter's, world axes.
    altitude_m: estimated z; barometer_m: the barometer's (None: none this tick).
    battery_fraction, battery_voltage_v (0: not measured), electrical_power_w: the model's.
    velocity_integral_mps2: (2,) the velocity loop's horizontal integrator.
    velocity_mps: (3,) the estimated velocity, world (for the wind).
    fix_received: a camera fix was applied this tick.
    """

    now_s: float
    airborne: bool
    imu: tuple[ImuSample, ...]
    command_radps: np.ndarray
    gyro_bias_radps: np.ndarray
    accel_bias_body_mps2: np.ndarray
    accel_bias_world_mps2: np.ndarray
    altitude_m: float
    barometer_m: float | None
    battery_fraction: float
    battery_voltage_v: float
    electrical_power_w: float
    velocity_integral_mps2: np.ndarray
    fix_received: bool
    velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))


class QuadDiagnoser:
    """Every quadrotor detector plus the escalation; `observe` every tick."""

    def __init__(self, quad: QuadrotorSpec, params: QuadDiagnosisParams | None = None) -> None:
        self.quad, self.params = quad, params or QuadDiagnosisParams()
        p = self.params
        confirm = {f"rotor_dead_{i}": p.dead_confirm_s for i in range(1, 5)}
        confirm["imu_gyro_bias"] = p.gyro_confirm_s
        self.escalation = Escalation(p.confirm_s, p.clear_s, confirm)
        self.rotors = RotorEffectiveness(quad)
        self.eta = np.ones(4)
        self._airborne_since_s: float | None = None
        self._gyro_ref: np.ndarray | None = None
        self._gyro_history: deque[np.ndarray] = deque(maxlen=p.gyro_noise_window)
        self._gyro_new, self._gyro_noise_radps = 0, 0.0
        self._baro_residual_m: float | None = None
        self._baro_datum_m: float | None = None  # the filtered residual at take-off
        self._last_fix_s: float | None = None
        self._last_s: float | None = None
        self.dead_rotor: int | None = None

    def observe(self, o: QuadObservation) -> Diagnosis:
        imu = self._imu(o)  # first: a noisy gyro suspends the rotor estimate
        noisy = any(c.code == "gyro_noisy" for c in imu)
        conditions = self._rotors(o, noisy) + imu + self._baro(o) + self._battery(o)
        conditions += self._wind_and_camera(o)
        self._last_s = o.now_s
        return self.escalation.update(o.now_s, conditions)

    def _rotors(self, o: QuadObservation, gyro_noisy: bool) -> list[Condition]:
        """Rotor effectiveness; not updated while the gyro is noisy (its 8 ms differences then
        carry more noise than a rotor's torque: 0.05 rad/s per sample against 0.4 rad/s)."""
        if not o.airborne:
            self.rotors.reset()
            self._airborne_since_s = None
            return []
        if self._airborne_since_s is None:
            self._airborne_since_s = o.now_s
        estimate = self.rotors.update(
            o.imu, o.command_radps, o.gyro_bias_radps, o.accel_bias_body_mps2
        )
        if estimate is not None and not gyro_noisy:
            self.eta = np.where(np.isnan(estimate.eta), self.eta, estimate.eta)
        p, out = self.params, []
        for i, eta in enumerate(self.eta, start=1):
            if self.dead_rotor == i or eta < p.dead_eta:
                self.dead_rotor = i
                out.append(Condition(f"rotor_dead_{i}", "critical", f"rotor {i} at {eta:.2f}"))
            elif eta < p.weak_eta:
                out.append(
                    Condition(f"rotor_weak_{i}", "degraded", f"rotor {i} gives {eta:.0%} thrust")
                )
        return out

    def _imu(self, o: QuadObservation) -> list[Condition]:
        p, out = self.params, []
        for sample in o.imu:
            self._gyro_history.append(np.asarray(sample.gyro_radps))
        accel, gyro = np.asarray(o.accel_bias_body_mps2), np.asarray(o.gyro_bias_radps)
        settled = (
            self._airborne_since_s is not None and o.now_s - self._airborne_since_s >= p.settle_s
        )
        if settled and self._gyro_ref is None:
            self._gyro_ref = gyro.copy()
        gyro_shift = _shift(gyro, self._gyro_ref)
        accel_max, gyro_max = float(np.max(abs(accel))), float(np.max(abs(gyro)))
        if accel_max > p.accel_bias_max_mps2:
            out.append(Condition("imu_accel_bias", "degraded", f"{accel.round(3)} m/s^2 (body)"))
        if gyro_shift > p.gyro_shift_radps or gyro_max > p.gyro_bias_max_radps:
            out.append(
                Condition(
                    "imu_gyro_bias", "degraded", f"{gyro.round(4)} rad/s, moved {gyro_shift:.4f}"
                )
            )
        self._gyro_new += len(o.imu)
        full = len(self._gyro_history) == self._gyro_history.maxlen
        if full and self._gyro_new >= p.gyro_noise_every:  # a fifth of the window at a time
            self._gyro_new = 0
            g = np.array(self._gyro_history)
            second = g[2:] - 2 * g[1:-1] + g[:-2]  # white noise: var 6 sigma^2
            self._gyro_noise_radps = float(np.sqrt(np.median(second**2, axis=0) / 0.455 / 6).max())
        if self._gyro_noise_radps > p.gyro_noise_max_radps:
            text = f"gyro noise {self._gyro_noise_radps:.4f} rad/s"
            out.append(Condition("gyro_noisy", "degraded", text))
        return out

    def _baro(self, o: QuadObservation) -> list[Condition]:
        """The barometer's offset from the estimate is its datum while on the ground (as an
        autopilot zeroes its barometer at arming); in flight, its change since then beyond
        baro_residual_max_m, or beyond 4 sigma of what the drift does in that flight time."""
        if o.barometer_m is None or self._last_s is None:
            return []
        p = self.params
        residual = o.barometer_m - o.altitude_m
        if self._baro_residual_m is None:
            self._baro_residual_m = residual
        alpha = min(1.0, (o.now_s - self._last_s) / p.baro_time_constant_s)
        self._baro_residual_m += alpha * (residual - self._baro_residual_m)
        if not o.airborne or self._airborne_since_s is None or self._baro_datum_m is None:
            self._baro_datum_m = self._baro_residual_m
            return []
        change = self._baro_residual_m - self._baro_datum_m
        flown_s = o.now_s - self._airborne_since_s
        drift_m = p.baro_drift_std_m * math.sqrt(
            2.0 * (1.0 - math.exp(-flown_s / p.baro_drift_time_constant_s))
        )
        if abs(change) > max(p.baro_residual_max_m, 4.0 * drift_m):
            text = f"barometer {change:+.2f} m off the estimate since take-off"
            return [Condition("baro_inconsistent", "degraded", text)]
        return []

    def _battery(self, o: QuadObservation) -> list[Condition]:
        p, b, out = self.params, self.quad.battery, []
        if o.battery_fraction < p.battery_critical_fraction:
            out.append(Condition("battery_critical", "critical", f"{o.battery_fraction:.0%} left"))
        elif o.battery_fraction < p.battery_low_fraction:
            out.append(Condition("battery_low", "degraded", f"{o.battery_fraction:.0%} left"))
        if o.battery_voltage_v > 0.0 and o.electrical_power_w > 0.0:
            used = 1.0 - o.battery_fraction
            cell = b.full_cell_voltage_v - (b.full_cell_voltage_v - b.empty_cell_voltage_v) * used
            current_a = o.electrical_power_w / o.battery_voltage_v
            resistance = (b.cells * cell - o.battery_voltage_v) / current_a
            if resistance > p.sag_resistance_factor * max(b.internal_resistance_ohm, 1e-3):
                text = f"pack resistance {resistance:.3f} ohm under {current_a:.1f} A"
                out.append(Condition("battery_sag", "degraded", text))
        return out

    def _wind_and_camera(self, o: QuadObservation) -> list[Condition]:
        """The wind: the velocity loop's integrator holds the steady force. With the model's
        linear drag c (QuadrotorSpec.linear_drag_coefficient_nspm) that force is
        c (v - w) / m, so the wind is w = v - I m / c: its own motion's drag is not wind (a
        1 m/s flight at c = 0.15 needs 0.28 m/s^2). Reported above wind_max_mps: the integrator
        lags the velocity by up to the 1 m/s cruise speed in a turn, and any other steady
        force reads as wind too (a 0.3 m/s^2 accelerometer bias the filter has not learned:
        1 m/s at c = 0.15), so 3 m/s.
        With no drag in the model (c = 0) a wind has no effect and none is looked for: any
        steady force left (an unlearned accelerometer bias, a weak rotor) is not wind."""
        p, out = self.params, []
        integral = np.asarray(o.velocity_integral_mps2[:2], dtype=float)
        drag = self.quad.linear_drag_coefficient_nspm
        if o.airborne and drag > 0.0:
            wind = np.asarray(o.velocity_mps[:2], dtype=float) - integral * self.quad.mass_kg / drag
            speed = float(np.hypot(*wind))
            if speed > p.wind_max_mps:
                text = f"wind about {speed:.1f} m/s from the velocity loop's steady force"
                out.append(Condition("wind_disturbance", "degraded", text))
        if o.fix_received or self._last_fix_s is None:
            self._last_fix_s = o.now_s
        elif o.now_s - self._last_fix_s > p.camera_timeout_s:
            text = f"no camera fix for {o.now_s - self._last_fix_s:.1f} s"
            out.append(Condition("camera_stale", "degraded", text))
        return out


def electrical_power_w(quad: QuadrotorSpec, rotor_speeds_radps: np.ndarray) -> float:
    """The power the pack delivers at these rotor speeds: shaft power d sum W^3 over the
    propulsion efficiency plus the avionics (the model of QuadrotorSpec.hover_power_w)."""
    shaft = quad.drag_coefficient_nms2 * float(np.sum(np.asarray(rotor_speeds_radps) ** 3))
    return shaft / quad.battery.propulsion_efficiency + quad.battery.avionics_power_w


def _shift(value: np.ndarray, reference: np.ndarray | None) -> float:
    """Largest per-axis change since the reference (0 before there is one)."""
    return 0.0 if reference is None else float(np.max(np.abs(value - reference)))

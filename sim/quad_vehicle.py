"""One simulated quadrotor inside the sim's tick: the 6-DoF model and its onboard sensors.

The tick (sim dt, e.g. 10 ms) is cut into IMU periods of at most 1 / 200 s (the IMU's rate is
the smallest multiple of the tick rate at or above `IMU_MIN_RATE_HZ`). Over each period the
rotor command is held and the model (sim/vehicles/quadrotor.py) is stepped with its own RK4
sub-steps (<= 2 ms); at the end of each the IMU is sampled (sim/vehicles/quad_sensors.py) and
the vehicle's position is recorded for the contact checks. Once per tick: the barometer and the
battery. The overhead camera's 3D fix and yaw are taken by the sim node with the camera's rate,
latency and dropouts, like the ground robots' fixes.

The body is a vertical cylinder of the model's rotor span (body_radius_m) and height
body_height_m standing on the model's z (z = 0 on the ground): its centre is at z + h / 2.
A touchdown faster than touchdown_speed_mps is a crash: recorded once, the vehicle then sits.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import msgspec
import numpy as np

from messages.scenario import FaultSpec, QuadrotorSpec, VehicleSpec
from messages.sim import ImuSample, TruePose
from sim.faults import FaultSchedule
from sim.vehicles.quad_sensors import (
    BarometerParams,
    BatteryParams,
    ImuBiases,
    ImuParams,
    discharge_mah,
    initial_imu_biases,
    measure_barometer,
    measure_battery,
    measure_imu,
)
from sim.vehicles.quadrotor import QuadrotorParams, QuadrotorState, StepResult, step

NS = 1_000_000_000
IMU_MIN_RATE_HZ = 200.0


def quadrotor_params(spec: QuadrotorSpec) -> QuadrotorParams:
    """The model's parameters from the scenario's `[quadrotor]` section (same field names)."""
    fields = msgspec.structs.asdict(spec)
    fields.pop("battery")
    return QuadrotorParams(**fields)


def battery_params(spec: QuadrotorSpec) -> BatteryParams:
    """The pack's parameters from `[quadrotor.battery]` (same field names, less the reserve)."""
    fields = msgspec.structs.asdict(spec.battery)
    fields.pop("reserve_fraction")
    return BatteryParams(**fields)


def imu_periods_per_tick(dt_s: float) -> int:
    """IMU samples per tick: the fewest that make the IMU rate >= IMU_MIN_RATE_HZ."""
    return max(1, math.ceil(dt_s * IMU_MIN_RATE_HZ - 1e-9))


@dataclass(frozen=True)
class QuadFaults:
    """The faults in force on one quadrotor this tick (sim/node.py gathers them).

    thrust_scale: per rotor, [0, 1]. wind_mps: world. accel_bias_mps2, gyro_bias_radps: IMU
    steps (body). gyro_noise_radps: extra white noise per gyro sample. baro_offset_m: added to
    the barometer. resistance_scale: on the pack's internal resistance.
    """

    thrust_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_noise_radps: float = 0.0
    baro_offset_m: float = 0.0
    resistance_scale: float = 1.0


NO_FAULTS = QuadFaults()
QUAD_FAULT_KINDS = (
    "rotor_thrust",
    "rotor_dead",
    "imu_accel_bias",
    "imu_gyro_bias",
    "gyro_noise",
    "baro_drift",
    "battery_sag",
    "wind",
)


def faults_in_force(schedule: FaultSchedule, vid: int, now_s: float) -> QuadFaults:
    """The quadrotor faults in force on vehicle `vid` at now_s (sums of vectors, products of
    scales, the smallest thrust scale per rotor)."""
    active = {kind: schedule.active(vid, now_s, kind) for kind in QUAD_FAULT_KINDS}
    if not any(active.values()):
        return NO_FAULTS
    scale = [1.0, 1.0, 1.0, 1.0]
    for fault in active["rotor_thrust"]:
        scale[fault.rotor - 1] = min(scale[fault.rotor - 1], min(fault.scale, 1.0))
    for fault in active["rotor_dead"]:
        scale[fault.rotor - 1] = 0.0
    return QuadFaults(
        thrust_scale=(scale[0], scale[1], scale[2], scale[3]),
        wind_mps=_sum_vectors(active["wind"]),
        accel_bias_mps2=_sum_vectors(active["imu_accel_bias"]),
        gyro_bias_radps=_sum_vectors(active["imu_gyro_bias"]),
        gyro_noise_radps=sum(f.std_radps for f in active["gyro_noise"]),
        baro_offset_m=sum(f.rate_per_s * (now_s - f.at_s) for f in active["baro_drift"]),
        resistance_scale=math.prod(f.scale for f in active["battery_sag"]),
    )


@dataclass
class TickResult:
    """What one tick of one quadrotor gave: IMU samples, contact track (n, 3) of cylinder
    centres, and the speed of a crash in the tick (None: no crash)."""

    imu: tuple[ImuSample, ...]
    centres_m: np.ndarray
    crash_speed_mps: float | None


@dataclass
class SimQuad:
    """A quadrotor's truth, its command and its sensors' own states."""

    vehicle_id: int
    params: QuadrotorParams
    state: QuadrotorState
    imu_params: ImuParams
    biases: ImuBiases
    baro_params: BarometerParams = field(default_factory=BarometerParams)
    battery_params: BatteryParams = field(default_factory=BatteryParams)
    command_radps: np.ndarray = field(default_factory=lambda: np.zeros(4))
    baro_drift_m: float = 0.0
    charge_used_mah: float = 0.0
    power_w: float = 0.0
    crashed: bool = False
    collisions: int = 0
    in_collision: bool = False
    distance_m: float = 0.0
    last_actuation_s: float = 0.0
    last: StepResult | None = None

    @classmethod
    def create(
        cls, spec: VehicleSpec, params: QuadrotorParams, dt_s: float, rng: np.random.Generator
    ) -> SimQuad:
        imu = ImuParams(rate_hz=imu_periods_per_tick(dt_s) / dt_s)
        state = QuadrotorState(
            position_m=(spec.x_m, spec.y_m, spec.z_m),
            attitude_rad=(0.0, 0.0, spec.yaw_rad),
            on_ground=spec.z_m == 0.0,
        )
        if spec.z_m > 0.0:  # started in the air: rotors at hover speed
            w = params.hover_rotor_speed_radps()
            state = QuadrotorState(
                position_m=state.position_m,
                attitude_rad=state.attitude_rad,
                rotor_speeds_radps=(w, w, w, w),
            )
        return cls(spec.id, params, state, imu, initial_imu_biases(imu, rng))

    @property
    def half_height_m(self) -> float:
        return 0.5 * self.params.body_height_m

    def centre_m(self) -> np.ndarray:
        x, y, z = self.state.position_m
        return np.array([x, y, z + self.half_height_m])

    def tick(
        self,
        now_ns: int,
        dt_s: float,
        rng: np.random.Generator,
        faults: QuadFaults = NO_FAULTS,
    ) -> TickResult:
        """Step the model over one tick, sampling the IMU every period."""
        periods = imu_periods_per_tick(dt_s)
        h_s = dt_s / periods
        command = np.zeros(4) if self.crashed else self.command_radps
        samples: list[ImuSample] = []
        centres = np.empty((periods, 3))
        crash: float | None = None
        for index in range(periods):
            before = self.state.position_m
            result = step(
                self.state,
                self.params,
                command,
                h_s,
                wind_mps=faults.wind_mps,
                rotor_thrust_scale=faults.thrust_scale,
            )
            self.state, self.last = result.state, result
            self.distance_m += math.dist(before, self.state.position_m)
            if result.crashed and not self.crashed:
                self.crashed, crash = True, result.touchdown_speed_mps
                command = np.zeros(4)
            reading, self.biases = measure_imu(
                self.biases,
                self.imu_params,
                result.body_rates_radps,
                result.specific_force_body_mps2,
                rng,
            )
            stamp = now_ns + round((index + 1) * h_s * NS)
            samples.append(_faulty(stamp, reading.gyro_radps, reading.accel_mps2, faults, rng))
            centres[index] = self.centre_m()
        self.power_w = self.last.rotor_power_w if self.last is not None else 0.0
        return TickResult(tuple(samples), centres, crash)

    def barometer_m(
        self, dt_s: float, rng: np.random.Generator, faults: QuadFaults = NO_FAULTS
    ) -> float:
        reading, self.baro_drift_m = measure_barometer(
            self.baro_drift_m, self.baro_params, self.state.position_m[2], dt_s, rng
        )
        return reading.altitude_m + faults.baro_offset_m

    def battery(
        self, dt_s: float, rng: np.random.Generator, faults: QuadFaults = NO_FAULTS
    ) -> tuple[float, float]:
        """(terminal voltage V, remaining fraction) after drawing this tick's power."""
        params = self.battery_params
        if faults.resistance_scale != 1.0:
            resistance = params.internal_resistance_ohm * faults.resistance_scale
            params = dataclasses.replace(params, internal_resistance_ohm=resistance)
        reading = measure_battery(params, self.charge_used_mah, self.power_w, rng)
        self.charge_used_mah = discharge_mah(self.charge_used_mah, reading.current_a, dt_s)
        return reading.voltage_v, reading.remaining_fraction


def _faulty(
    stamp_ns: int,
    gyro_radps: tuple[float, float, float],
    accel_mps2: tuple[float, float, float],
    faults: QuadFaults,
    rng: np.random.Generator,
) -> ImuSample:
    """An IMU sample with the IMU faults in force added (bias steps, extra gyro noise)."""
    if faults is NO_FAULTS:
        return ImuSample(stamp_ns=stamp_ns, gyro_radps=gyro_radps, accel_mps2=accel_mps2)
    gyro = np.add(gyro_radps, faults.gyro_bias_radps)
    if faults.gyro_noise_radps > 0.0:
        gyro = gyro + rng.normal(0.0, faults.gyro_noise_radps, 3)
    accel = np.add(accel_mps2, faults.accel_bias_mps2)
    return ImuSample(
        stamp_ns=stamp_ns,
        gyro_radps=(float(gyro[0]), float(gyro[1]), float(gyro[2])),
        accel_mps2=(float(accel[0]), float(accel[1]), float(accel[2])),
    )


def rotor_command(speeds: tuple[float, ...]) -> np.ndarray:
    """A quadrotor's rotor command from an Actuation: four finite speeds, else motors off."""
    if len(speeds) != 4 or not all(math.isfinite(w) for w in speeds):
        return np.zeros(4)
    return np.array(speeds, dtype=float)


def _sum_vectors(faults: list[FaultSpec]) -> tuple[float, float, float]:
    total = np.sum([f.vector for f in faults], axis=0) if faults else np.zeros(3)
    return (float(total[0]), float(total[1]), float(total[2]))


def true_pose(quad: SimQuad) -> TruePose:
    (x_m, y_m, z_m), (roll, pitch, yaw) = quad.state.position_m, quad.state.attitude_rad
    return TruePose(
        vehicle_id=quad.vehicle_id,
        x_m=x_m,
        y_m=y_m,
        yaw_rad=yaw,
        z_m=z_m,
        roll_rad=roll,
        pitch_rad=pitch,
        crashed=quad.crashed,
    )

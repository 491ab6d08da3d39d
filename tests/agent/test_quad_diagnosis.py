"""The quadrotor's detectors (agent/health/quad_diagnosis.py) on synthetic observations whose
truth is set by hand: each raises its code when its quantity crosses the bound, not before,
through the shared escalation (0.5 s debounce)."""

from __future__ import annotations

import math

import numpy as np

from agent.health.quad_diagnosis import (
    QuadDiagnoser,
    QuadDiagnosisParams,
    QuadObservation,
    electrical_power_w,
)
from messages.scenario import QuadBatterySpec, QuadrotorSpec

DT_S = 0.01
HOVER = math.sqrt(0.53 * 9.81 / (4 * 3.13e-5))


def observation(now_s: float, **fields: object) -> QuadObservation:
    base: dict[str, object] = {
        "now_s": now_s,
        "airborne": False,  # no IMU samples here: the rotor estimate stays out of it
        "imu": (),
        "command_radps": np.full(4, HOVER),
        "gyro_bias_radps": np.zeros(3),
        "accel_bias_body_mps2": np.zeros(3),
        "accel_bias_world_mps2": np.zeros(3),
        "altitude_m": 2.0,
        "barometer_m": 2.0,
        "battery_fraction": 0.9,
        "battery_voltage_v": 0.0,
        "electrical_power_w": 0.0,
        "velocity_integral_mps2": np.zeros(2),
        "fix_received": True,
    }
    base.update(fields)
    return QuadObservation(**base)  # type: ignore[arg-type]


def run(diagnoser: QuadDiagnoser, seconds: float, **fields: object) -> list[tuple[float, tuple]]:
    """(time, codes) of every tick over `seconds` with the same observation fields."""
    out = []
    start = diagnoser._last_s or 0.0
    for k in range(1, int(round(seconds / DT_S)) + 1):
        now = start + k * DT_S
        out.append((now, diagnoser.observe(observation(now, **fields)).codes))
    return out


def first(trace: list[tuple[float, tuple]], code: str) -> float | None:
    return next((t for t, codes in trace if code in codes), None)


def test_wind_is_the_steady_force_less_the_vehicles_own_drag() -> None:
    """With drag c = 0.15 N s/m the velocity loop holds c (v - w) / m. Flying at 2 m/s in
    still air (0.57 m/s^2 of its own drag, which a bound on the force alone would call wind)
    is no wind;
    hovering in a 4 m/s wind is (above the 3 m/s bound), raised after the
    0.5 s debounce."""
    quad = QuadrotorSpec(linear_drag_coefficient_nspm=0.15)
    still = QuadDiagnoser(quad)
    own_drag = np.array([0.15 * 2.0 / quad.mass_kg, 0.0])
    trace = run(
        still,
        3.0,
        airborne=True,
        velocity_mps=np.array([2.0, 0.0, 0.0]),
        velocity_integral_mps2=own_drag,
    )
    assert first(trace, "wind_disturbance") is None
    windy = QuadDiagnoser(quad)
    held = np.array([0.15 * (0.0 - 4.0) / quad.mass_kg, 0.0])
    trace = run(windy, 3.0, airborne=True, velocity_integral_mps2=held)
    raised = first(trace, "wind_disturbance")
    assert raised is not None and abs(raised - 0.5) <= 2 * DT_S


def test_battery_sag_is_the_resistance_under_load() -> None:
    """V = V_oc - R I with I = P / V: at the nominal 0.03 ohm nothing; at 10x it is raised."""
    quad = QuadrotorSpec()
    b: QuadBatterySpec = quad.battery
    power = electrical_power_w(quad, np.full(4, HOVER))
    voc = b.cells * (b.full_cell_voltage_v - (b.full_cell_voltage_v - b.empty_cell_voltage_v) * 0.1)

    def terminal(r_ohm: float) -> float:  # the smaller root of R I^2 - V_oc I + P = 0
        current = (voc - math.sqrt(voc * voc - 4 * r_ohm * power)) / (2 * r_ohm)
        return voc - r_ohm * current

    for r_ohm, expected in ((0.03, False), (0.3, True)):
        trace = run(
            QuadDiagnoser(quad), 1.0, battery_voltage_v=terminal(r_ohm), electrical_power_w=power
        )
        assert (first(trace, "battery_sag") is not None) is expected


def test_a_drifting_barometer_is_raised_past_half_a_metre() -> None:
    """The residual is low-passed over 1 s and judged from its value at take-off: a barometer
    0.4 m further off in flight never raises it, 0.8 m further off raises it once the filtered
    change passes 0.5 m (ln(0.8 / 0.3) = 0.98 s from the step) plus the debounce. The 4-sigma
    drift bound is below 0.5 m over these 5 s of flight (0.5 sqrt(2 (1 - e^(-5/300))) = 0.09 m
    of drift std), so 0.5 m is the bound here."""
    offset = 0.7  # the barometer's own zero, 0.7 m off: the datum taken on the ground
    for step_m, raises in ((0.4, False), (0.8, True)):
        diagnoser = QuadDiagnoser(QuadrotorSpec())
        assert first(run(diagnoser, 2.0, barometer_m=2.0 + offset), "baro_inconsistent") is None
        trace = run(diagnoser, 5.0, airborne=True, barometer_m=2.0 + offset + step_m)
        raised = first(trace, "baro_inconsistent")
        assert (raised is not None) is raises, step_m
        if raised is not None:
            assert abs(raised - 2.0 - (math.log(0.8 / 0.3) + 0.5)) <= 0.05


def test_a_barometer_off_by_its_turn_on_offset_is_not_a_fault() -> None:
    """The sim's barometer starts anywhere within its 0.5 m-std drift (sim/vehicles/
    quad_sensors.py): 0.9 m off on the ground, and unchanged in a minute of flight, it is
    never raised; the same 0.9 m appearing in flight is."""
    diagnoser = QuadDiagnoser(QuadrotorSpec())
    run(diagnoser, 2.0, barometer_m=2.9)
    assert first(run(diagnoser, 60.0, airborne=True, barometer_m=2.9), "baro_inconsistent") is None
    late = QuadDiagnoser(QuadrotorSpec())
    run(late, 2.0, barometer_m=2.0)
    assert first(run(late, 5.0, airborne=True, barometer_m=2.9), "baro_inconsistent") is not None


def test_battery_levels_and_camera_staleness() -> None:
    params = QuadDiagnosisParams()
    low = run(QuadDiagnoser(QuadrotorSpec()), 1.0, battery_fraction=0.15)
    assert first(low, "battery_low") is not None and first(low, "battery_critical") is None
    critical = QuadDiagnoser(QuadrotorSpec())
    trace = run(critical, 1.0, battery_fraction=0.05)
    assert first(trace, "battery_critical") is not None
    assert critical.observe(observation(2.0)).level == "critical"  # latched
    stale = QuadDiagnoser(QuadrotorSpec())
    run(stale, 0.1)
    trace = run(stale, 3.0, fix_received=False)
    raised = first(trace, "camera_stale")
    assert raised is not None
    assert abs(raised - 0.1 - params.camera_timeout_s - params.confirm_s) <= 2 * DT_S

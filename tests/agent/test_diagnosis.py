"""Tests of the onboard self-diagnosis: silent on healthy runs, prompt on every injected fault.

The rig is the agent's own chain on the simulated vehicle, in the agent node's order per tick:
encoder speeds (averaged over the last tick, 0.05 rad/s noise) -> PoseEstimator.predict, a
10 Hz camera fix (1 cm noise, 2 % dropout) -> update_position and its NIS, the PI wheel loops
-> duties, Diagnoser.observe, then diffdrive.step over the tick. Latencies are in sim time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pytest

from agent.control.pi import PIGains, WheelSpeedController
from agent.estimation.kalman import EstimatorParams, PoseEstimator
from agent.health.diagnosis import Diagnoser, Diagnosis, DiagnosisParams, Fault
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step

VEHICLE = DiffDriveParams()
ESTIMATOR = EstimatorParams()  # the agent's defaults: 0.1 rad/s wheels, 1 cm camera
PARAMS = DiagnosisParams()
DT_S = 0.05  # 20 Hz, the sim's tick
CAMERA_EVERY_TICKS = 2  # 10 Hz fixes
CAMERA_DROPOUT = 0.02
CAMERA_STD_M = 0.01
ENCODER_STD_RADPS = 0.05
MAX_COMMAND_RADPS = 12.0  # feasible: below the 15 rad/s the motors reach at duty 1
HEALTHY_SEEDS = range(12)
HEALTHY_MINUTES = 10.0
HEALTHY_VEHICLE_HOURS = len(HEALTHY_SEEDS) * HEALTHY_MINUTES / 60.0  # 2.0 h, zero alarms
FAULT_AT_S = 20.0

Trace = list[tuple[float, Diagnosis]]


@dataclass(frozen=True)
class Injection:
    """A fault in force from at_s until until_s (sim s). Wheels are "left" or "right"."""

    at_s: float = FAULT_AT_S
    until_s: float = math.inf
    blocked_wheel: str | None = None  # its true speed forced to 0
    dead_wheel: str | None = None  # its duty has no effect (the motor coasts to a stop)
    big_wheel: str | None = None  # its true radius 1.5x nominal
    radius_ratio: tuple[str, float] | None = None  # what a radius learner reports (else 1)
    camera_bias_x_m: float = 0.0
    camera_dropout: bool = False
    encoder_loss: bool = False
    kidnap_dx_m: float = 0.0  # the vehicle moved once, at at_s

    def active(self, now_s: float) -> bool:
        return self.at_s <= now_s < self.until_s


def healthy_battery(now_s: float) -> float:
    """A battery draining from full to 70 % in half an hour."""
    return 1.0 - 0.3 * now_s / 1800.0


def smooth_commands(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 2) random smooth wheel-speed setpoints (rad/s): 8 sinusoids per wheel (periods 5 s
    to 200 s) under a smooth go/stop envelope (stops of tens of seconds), |.| <= 12 rad/s."""
    t = np.arange(n)[:, None, None] * DT_S
    freq_hz = rng.uniform(0.005, 0.2, (1, 8, 2))
    phase = rng.uniform(0.0, 2.0 * math.pi, (1, 8, 2))
    amplitude = rng.uniform(0.3, 1.0, (1, 8, 2))
    raw = (amplitude * np.sin(2.0 * math.pi * freq_hz * t + phase)).sum(axis=1)
    raw *= MAX_COMMAND_RADPS / np.abs(raw).max()
    go = 1.5 * np.sin(2.0 * math.pi * t[:, 0, 0] / 150.0 + rng.uniform(0.0, 2.0 * math.pi))
    gate = np.clip(go + 0.5, 0.0, 1.0)
    envelope = gate * gate * (3.0 - 2.0 * gate)  # smoothstep: continuous slope
    return np.asarray(raw * envelope[:, None])


def cruise_commands(n: int) -> np.ndarray:
    """(n, 2) a steady weave at 8 +- 2 rad/s (~0.24 m/s), for repeatable detection times."""
    t = np.arange(n) * DT_S
    weave = 2.0 * np.sin(0.3 * t)
    return np.stack([8.0 + weave, 8.0 - weave], axis=1)


def simulate(
    seed: int,
    commands: np.ndarray,
    injection: Injection | None = None,
    battery: Callable[[float], float] = healthy_battery,
    reset_at_s: float = math.inf,
    params: DiagnosisParams = PARAMS,
) -> Trace:
    """One vehicle for len(commands) ticks; the diagnosis of every tick with its sim time."""
    rng = np.random.default_rng(seed)
    n = len(commands)
    encoder_noise = rng.normal(0.0, ENCODER_STD_RADPS, (n, 2))
    camera_noise = rng.normal(0.0, CAMERA_STD_M, (n, 2))
    camera_missed = rng.random(n) < CAMERA_DROPOUT
    battery_noise = rng.normal(0.0, 0.003, n)
    fault = injection or Injection(at_s=math.inf)
    truth = DiffDriveState(0.0, 0.0, 0.0)
    estimator = PoseEstimator(0.0, 0.0, 0.0, ESTIMATOR)
    wheels = WheelSpeedController(PIGains(), VEHICLE.max_wheel_speed_radps)
    diagnoser = Diagnoser(params)
    measured = (0.0, 0.0)
    kidnapped = False
    trace: Trace = []
    for k in range(n):
        now_s = k * DT_S
        on = fault.active(now_s)
        if on and fault.kidnap_dx_m and not kidnapped:
            truth, kidnapped = replace(truth, x_m=truth.x_m + fault.kidnap_dx_m), True
        encoder_received = not (on and fault.encoder_loss)
        if k > 0 and encoder_received:
            estimator.predict(measured[0], measured[1], DT_S)
        nis = None
        fix_received = (
            k % CAMERA_EVERY_TICKS == 0
            and not camera_missed[k]
            and not (on and fault.camera_dropout)
        )
        if fix_received:
            bias_m = fault.camera_bias_x_m if on else 0.0
            nis = estimator.update_position(
                truth.x_m + bias_m + camera_noise[k, 0], truth.y_m + camera_noise[k, 1]
            )
        seen = measured if encoder_received else (0.0, 0.0)
        command_left, command_right = float(commands[k, 0]), float(commands[k, 1])
        duty_left, duty_right = wheels.update(command_left, command_right, *seen, DT_S)
        ratios: dict[str, float | None] = {"left": None, "right": None}
        if fault.radius_ratio is not None:  # the learner reports nominal outside the fault
            ratios[fault.radius_ratio[0]] = fault.radius_ratio[1] if on else 1.0
        if now_s >= reset_at_s:
            diagnoser.reset()
            reset_at_s = math.inf
        diagnosis = diagnoser.observe(
            now_s,
            commanded_left_radps=command_left,
            commanded_right_radps=command_right,
            measured_left_radps=seen[0],
            measured_right_radps=seen[1],
            duty_left=duty_left,
            duty_right=duty_right,
            nis=nis,
            fix_received=fix_received,
            encoder_received=encoder_received,
            battery_fraction=battery(now_s) + float(battery_noise[k]),
            radius_ratio_left=ratios["left"],
            radius_ratio_right=ratios["right"],
        )
        trace.append((now_s, diagnosis))
        truth, measured = _physics(truth, fault if on else None, duty_left, duty_right)
        measured = (measured[0] + encoder_noise[k, 0], measured[1] + encoder_noise[k, 1])
    return trace


def _physics(
    truth: DiffDriveState, fault: Injection | None, duty_left: float, duty_right: float
) -> tuple[DiffDriveState, tuple[float, float]]:
    """The truth after one tick and the wheel speeds averaged over it (as the sim's encoders)."""
    duty = {"left": duty_left, "right": duty_right}
    radius: dict[str, float | None] = {"left": None, "right": None}
    before = truth
    if fault is not None:
        if fault.dead_wheel:
            duty[fault.dead_wheel] = 0.0
        if fault.blocked_wheel:
            duty[fault.blocked_wheel] = 0.0
            before = replace(before, **{f"wheel_{fault.blocked_wheel}_radps": 0.0})
        if fault.big_wheel:
            radius[fault.big_wheel] = 1.5 * VEHICLE.wheel_radius_m
    after = step(
        before, VEHICLE, duty["left"], duty["right"], DT_S, radius["left"], radius["right"]
    )
    return after, (
        0.5 * (before.wheel_left_radps + after.wheel_left_radps),
        0.5 * (before.wheel_right_radps + after.wheel_right_radps),
    )


def first_raised(trace: Trace, code: str) -> tuple[float, Fault]:
    """The sim time of the first tick at which `code` is raised, and the fault."""
    for now_s, diagnosis in trace:
        for fault in diagnosis.faults:
            if fault.code == code:
                return now_s, fault
    raise AssertionError(f"{code} never raised")


def ok_from(trace: Trace) -> float:
    """The sim time from which the level stays "ok" to the end of the trace (inf: never)."""
    for index in range(len(trace) - 1, -1, -1):
        if trace[index][1].level != "ok":
            return trace[index + 1][0] if index + 1 < len(trace) else math.inf
    return trace[0][0]


def run_fault(
    injection: Injection,
    duration_s: float,
    battery: Callable[[float], float] = healthy_battery,
    reset_at_s: float = math.inf,
) -> Trace:
    """The cruise with `injection`, checked silent before the fault."""
    commands = cruise_commands(round(duration_s / DT_S))
    trace = simulate(3, commands, injection, battery=battery, reset_at_s=reset_at_s)
    before = [d for t, d in trace if t < injection.at_s]
    assert all(d.level == "ok" for d in before), "alarm before the fault"
    return trace


# -- healthy: no false alarms -------------------------------------------------------------------


@pytest.mark.parametrize("seed", HEALTHY_SEEDS)
def test_healthy_vehicle_never_alarms(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    trace = simulate(seed, smooth_commands(rng, round(HEALTHY_MINUTES * 60.0 / DT_S)))
    raised = {f.code for _, d in trace for f in d.faults}
    assert not raised
    assert all(d.level == "ok" for _, d in trace)


# -- detection: one fault kind at a time --------------------------------------------------------


@pytest.mark.parametrize("side", ["left", "right"])
def test_blocked_wheel_is_critical_and_latches(side: str) -> None:
    trace = run_fault(Injection(blocked_wheel=side, until_s=30.0), 40.0, reset_at_s=35.0)
    raised_s, fault = first_raised(trace, f"wheel_blocked_{side}")
    # blocked_time_s 0.5 + confirm_s 0.5 + one tick for the duty to pass 0.5
    assert fault.level == "critical"
    assert raised_s - FAULT_AT_S <= 1.1
    latched = [d for t, d in trace if 30.0 + PARAMS.clear_s < t < 35.0]
    assert all(f"wheel_blocked_{side}" in d.codes and d.level == "critical" for d in latched)
    assert trace[-1][1].level == "ok"  # reset at 35 s with the wheel free again


def test_dead_motor_is_critical() -> None:
    trace = run_fault(Injection(dead_wheel="right"), 30.0)
    raised_s, fault = first_raised(trace, "motor_dead_right")
    # the PI saturates within a tick or two, then motor_dead_time_s 1.0 + confirm_s 0.5
    assert fault.level == "critical"
    assert raised_s - FAULT_AT_S <= 1.7
    # without motor current a still wheel is also reported blocked; the other wheel is fine
    assert "wheel_blocked_right" in trace[-1][1].codes
    assert not [c for c in trace[-1][1].codes if c.endswith("_left")]


def test_learned_radius_off_nominal_is_degraded_and_clears() -> None:
    trace = run_fault(Injection(radius_ratio=("right", 1.5), until_s=30.0), 40.0)
    raised_s, fault = first_raised(trace, "wheel_slip_or_radius_right")
    assert fault.level == "degraded"
    assert raised_s - FAULT_AT_S <= PARAMS.confirm_s + DT_S
    assert trace[-1][1].level == "ok"
    assert ok_from(trace) - 30.0 <= PARAMS.clear_s + DT_S


def test_big_wheel_makes_the_estimator_inconsistent_then_clears() -> None:
    trace = run_fault(Injection(big_wheel="right", until_s=23.0), 60.0)
    raised_s, fault = first_raised(trace, "estimator_inconsistent")
    assert fault.level == "degraded"
    assert raised_s - FAULT_AT_S <= 2.0
    assert "position_jump" not in {f.code for _, d in trace for f in d.faults}
    assert ok_from(trace) - 23.0 <= 20.0  # the filter re-converges (measured ~14 s)


def test_camera_bias_is_detected_not_taken_for_a_jump_and_clears() -> None:
    """A constant bias is seen at its onset and its end: the camera is the only absolute
    reference, so once the filter has moved onto the biased fixes nothing contradicts it."""
    trace = run_fault(Injection(camera_bias_x_m=0.1, until_s=35.0), 60.0)
    raised_s, fault = first_raised(trace, "estimator_inconsistent")
    assert fault.level == "degraded"
    assert raised_s - FAULT_AT_S <= 0.7  # the next fix + confirm_s
    assert "position_jump" not in {f.code for _, d in trace for f in d.faults}
    assert all(d.level == "ok" for t, d in trace if 30.0 <= t < 35.0)  # absorbed
    assert ok_from(trace) - 35.0 <= 10.0  # the bias going is a step too (measured ~7 s)


def test_camera_dropout_is_stale_and_clears() -> None:
    trace = run_fault(Injection(camera_dropout=True, until_s=30.0), 40.0)
    raised_s, fault = first_raised(trace, "camera_stale")
    assert fault.level == "degraded"
    # camera_timeout_s 1.0 after the last fix (<= one period before at_s) + confirm_s 0.5
    assert raised_s - FAULT_AT_S <= PARAMS.camera_timeout_s + PARAMS.confirm_s + DT_S
    assert {f.code for _, d in trace for f in d.faults} == {"camera_stale"}
    assert ok_from(trace) - 30.0 <= PARAMS.clear_s + DT_S


def test_encoder_loss_is_critical_and_latches() -> None:
    trace = run_fault(Injection(encoder_loss=True, until_s=25.0), 35.0)
    raised_s, fault = first_raised(trace, "encoder_stale")
    assert fault.level == "critical"
    assert raised_s - FAULT_AT_S <= PARAMS.encoder_timeout_s + PARAMS.confirm_s + DT_S
    final = trace[-1][1]
    assert final.level == "critical"
    assert "latched" in next(f for f in final.faults if f.code == "encoder_stale").evidence


def test_kidnap_is_a_position_jump_and_clears() -> None:
    trace = run_fault(Injection(kidnap_dx_m=0.5), 90.0)
    raised_s, fault = first_raised(trace, "position_jump")
    assert fault.level == "degraded"
    assert raised_s - FAULT_AT_S <= CAMERA_EVERY_TICKS * DT_S + PARAMS.confirm_s
    assert ok_from(trace) - FAULT_AT_S <= 20.0  # the filter re-converges (measured ~14 s)


def test_battery_low_then_critical_which_latches() -> None:
    """Drains from 30 % at 1 %/s from 10 s, is swapped for a full one at 50 s. The reading's
    noise (0.003) moves a crossing by 0.3 s per sigma at this slope: 0.9 s is 3 sigma."""

    def battery(now_s: float) -> float:
        return 1.0 if now_s >= 50.0 else min(0.3, 0.3 - 0.01 * (now_s - 10.0))

    trace = run_fault(Injection(), 60.0, battery=battery)  # 0.2 at 20 s, 0.1 at 30 s
    low_s, low = first_raised(trace, "battery_low")
    critical_s, critical = first_raised(trace, "battery_critical")
    assert (low.level, critical.level) == ("degraded", "critical")
    assert abs(low_s - (20.0 + PARAMS.confirm_s)) <= 0.9
    assert abs(critical_s - (30.0 + PARAMS.confirm_s)) <= 0.9
    assert all("battery_low" not in d.codes for t, d in trace if t > 50.0 + PARAMS.clear_s)
    final = trace[-1][1]
    assert final.codes == ("battery_critical",) and final.level == "critical"


def test_setpoint_steps_up_to_full_reversal_never_alarm() -> None:
    """Steps of up to 24 rad/s (+12 to -12, one wheel against the other) are healthy: the
    filtered residual peaks ~3.6 rad/s but stays above the deadband for < confirm_s."""
    levels = [(0, 0), (12, 12), (0, 0), (-12, -12), (12, -12), (-12, 12), (0, 0), (6, 12)]
    commands = np.repeat(np.array(levels, dtype=float), round(5.0 / DT_S), axis=0)
    trace = simulate(5, commands)
    assert all(d.level == "ok" for _, d in trace)


# -- escalation: debounce, hysteresis, latch ----------------------------------------------------


def observe(diagnoser: Diagnoser, now_s: float, **inputs: float | bool | None) -> Diagnosis:
    """One tick of a healthy, still vehicle with a fix and a reading, except for `inputs`."""
    healthy: dict[str, float | bool | None] = {
        "commanded_left_radps": 0.0,
        "commanded_right_radps": 0.0,
        "measured_left_radps": 0.0,
        "measured_right_radps": 0.0,
        "duty_left": 0.0,
        "duty_right": 0.0,
        "nis": 2.0,
        "fix_received": True,
        "encoder_received": True,
        "battery_fraction": 0.9,
    }
    return diagnoser.observe(now_s, **(healthy | inputs))  # type: ignore[arg-type]


def ticks(start_s: float, end_s: float) -> list[float]:
    """Tick times from start_s (included) to end_s (excluded), DT_S apart."""
    return [start_s + k * DT_S for k in range(round((end_s - start_s) / DT_S))]


def test_flickering_signal_is_debounced_then_held() -> None:
    """A learned radius flickering 1.5 / 1.0: on-spells shorter than confirm_s never raise;
    once raised, off-spells shorter than clear_s never clear; a long off-spell clears."""
    diagnoser = Diagnoser(PARAMS)

    def flicker(start_s: float, end_s: float, on_s: float, off_s: float) -> list[Diagnosis]:
        out = []
        for now_s in ticks(start_s, end_s):
            on = (now_s - start_s) % (on_s + off_s) < on_s - 1e-9
            out.append(observe(diagnoser, now_s, radius_ratio_left=1.5 if on else 1.0))
        return out

    short_on = flicker(0.0, 9.6, on_s=0.4, off_s=0.4)  # ends off
    assert all(d.level == "ok" for d in short_on)
    held = flicker(10.0, 19.0, on_s=0.6, off_s=1.5)  # ends on
    raised = [d for d in held if d.faults]
    assert raised and held.index(raised[0]) == round(PARAMS.confirm_s / DT_S)
    assert all(d.level == "degraded" for d in held[held.index(raised[0]) :])
    assert len({d.faults[0].since_s for d in raised}) == 1  # one fault, never re-raised
    cleared = flicker(19.0, 25.0, on_s=0.0, off_s=1.0)
    first_ok = next(i for i, d in enumerate(cleared) if d.level == "ok")
    assert first_ok == round(PARAMS.clear_s / DT_S)
    assert all(d.level == "ok" for d in cleared[first_ok:])


def test_battery_hovering_at_a_threshold_does_not_flap() -> None:
    """Noise of +-0.01 around 0.2 raises battery_low once and keeps it: clearing needs 0.22."""
    diagnoser = Diagnoser(PARAMS)
    rng = np.random.default_rng(4)
    levels = [
        observe(diagnoser, now_s, battery_fraction=0.2 + float(rng.uniform(-0.01, 0.01))).level
        for now_s in ticks(0.0, 30.0)
    ]
    first = levels.index("degraded")
    assert first <= round(1.0 / DT_S) and set(levels[first:]) == {"degraded"}
    after = [observe(diagnoser, t, battery_fraction=0.25).level for t in ticks(30.0, 33.0)]
    assert after[-1] == "ok"


def test_critical_latches_until_reset_and_level_is_the_worst() -> None:
    diagnoser = Diagnoser(PARAMS)
    for now_s in ticks(0.0, 2.0):
        observe(diagnoser, now_s, battery_fraction=0.05)
    both = observe(diagnoser, 2.0, battery_fraction=0.05)
    assert both.level == "critical" and both.codes == ("battery_critical", "battery_low")
    for now_s in ticks(2.05, 10.0):
        latched = observe(diagnoser, now_s, battery_fraction=0.9)
    assert latched.codes == ("battery_critical",) and latched.level == "critical"
    diagnoser.reset()
    assert observe(diagnoser, 10.0).level == "ok"


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="confirm_s"):
        DiagnosisParams(confirm_s=-1.0)
    with pytest.raises(ValueError, match="battery_critical_fraction"):
        DiagnosisParams(battery_low_fraction=0.1, battery_critical_fraction=0.2)
    diagnoser = Diagnoser(PARAMS)
    observe(diagnoser, 5.0)
    with pytest.raises(ValueError, match="non-decreasing"):
        observe(diagnoser, 4.0)

"""One real multi-process run (lockstep, `swarm up`) of the mixed 3D fleet (issue 9's
integration test: 6 quadrotors and 2 ground robots, targets appearing, a rotor fault handled)
(sim/scenarios/city3d_mixed.toml, moved into the middle of a larger field: a quadrotor that
loses a rotor drifts 3-5 m while it comes down on the other two, agent/control/two_rotor.py)
with a different quadrotor fault in each of five quadrotors (and a gyro bias step later on
one of them) and a dead rotor in the sixth: each fault is detected onboard (which code, which
level, within what sim time), the healthy ground robots raise nothing, and the dead rotor's
vehicle goes critical and loses its target to another unit, which reaches it.

Latency bounds: health is reported at 1 Hz (agent/reports.py HEALTH_PERIOD_NS), so a fault is
seen at most 1 s after the detector raises it; the detector's own time is its confirm time
(0.5 s, agent/health/quad_diagnosis.py) plus what the physics takes to show the fault: the
barometer drifting at 0.3 m/s passes the 0.5 m bound after ~2 s; the 0.6 m/s^2 accelerometer
step is learned by the position filter within ~1 s. Bounds: 1 s + confirm + that."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.integration.conftest import ROOT, run_up

pytestmark = [pytest.mark.integration, pytest.mark.slow]

MIXED = ROOT / "sim" / "scenarios" / "city3d_mixed.toml"
AT_S = 6.0  # every quadrotor is flying to its target (assigned from 1 s, airborne by 3 s)
DEAD_AT_S = 8.0
FIELD_M = 6.0  # open ground added on every side of the city


def in_a_field(text: str, margin_m: float = FIELD_M) -> str:
    """The scenario with every x and y moved by margin_m and the map grown by twice that."""

    def moved(match: re.Match[str]) -> str:
        return f"{match.group(1)} = {float(match.group(2)) + margin_m}"

    text = re.sub(r"\b(x_m|y_m|xmin_m|xmax_m|ymin_m|ymax_m) = (-?[0-9.]+)", moved, text)

    def grown(match: re.Match[str]) -> str:
        return f"{match.group(1)} = {float(match.group(2)) + 2 * margin_m}"

    return re.sub(r"(?m)^(width_m|height_m) = ([0-9.]+)", grown, text)


# vehicle -> (fault fields, level, code, latency bound s)
CASES: dict[int, tuple[str, str, str, float]] = {
    2: ('kind = "rotor_thrust"\nrotor = 2\nscale = 0.7', "degraded", "rotor_weak_2", 2.0),
    3: ('kind = "imu_accel_bias"\nvector = [0.6, 0.0, 0.0]', "degraded", "imu_accel_bias", 3.0),
    4: ('kind = "gyro_noise"\nstd_radps = 0.05', "degraded", "gyro_noisy", 2.0),
    5: ('kind = "baro_drift"\nrate_per_s = 0.3', "degraded", "baro_inconsistent", 4.0),
    6: ('kind = "battery_sag"\nscale = 10.0', "degraded", "battery_sag", 2.0),
}


# A second fault on vehicle 5, later: a gyro bias step, learned by the estimator through the
# position filter (agent/estimation/quad_estimator.py tilt feedback: kp 1, ki 0.1, an
# overdamped loop whose slow pole is 0.114 rad/s, tau 8.8 s): the learned bias moves by the
# 0.01 rad/s shift bound (half the step) after ~0.69 tau = 6 s. Bound: 2 tau, plus the 0.75 s
# the tilt takes to leave the 0.15 m/s^2 deadband, the 3 s confirm (agent/health/
# quad_diagnosis.py gyro_confirm_s: longer than a healthy patrol's swings) and the 1 s report.
GYRO_AT_S = 12.0
GYRO_CASE = ('kind = "imu_gyro_bias"\nvector = [0.0, 0.02, 0.0]', "degraded", "imu_gyro_bias")
GYRO_LATENCY_S = 2 * 8.8 + 0.75 + 3.0 + 1.0  # its confirm is gyro_confirm_s, 3 s


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict]:
    tmp = tmp_path_factory.mktemp("quad_faults")
    text = in_a_field(MIXED.read_text())
    for vehicle, (fields, *_rest) in CASES.items():
        text += f"\n[[faults]]\nvehicle = {vehicle}\nat_s = {AT_S}\n{fields}\n"
    text += f'\n[[faults]]\nvehicle = 1\nat_s = {DEAD_AT_S}\nkind = "rotor_dead"\nrotor = 1\n'
    text += f"\n[[faults]]\nvehicle = 5\nat_s = {GYRO_AT_S}\n{GYRO_CASE[0]}\n"
    scenario = tmp / "faults.toml"
    scenario.write_text(text)
    # a hang guard, not a speed bound (run_up itself gives up at 300 s)
    return run_up(scenario, tmp / "runs", "--lockstep", "--wall-timeout-s", "280")


def _events(summary: dict, vehicle: int) -> list[dict]:
    events = summary["health_events"]
    return [e for e in events if e["vehicle_id"] == vehicle and e["level"] != "ok"]


@pytest.mark.parametrize("vehicle", CASES)
def test_each_quadrotor_fault_is_detected(vehicle: int, fault_run: tuple[int, str, dict]) -> None:
    _, stdout, summary = fault_run
    _, level, code, latency_s = CASES[vehicle]
    mine = _events(summary, vehicle)
    assert [e for e in mine if e["t_s"] < AT_S] == [], "raised before the fault"
    detected = [e for e in mine if e["level"] == level and code in e["fault_codes"]]
    assert detected, (mine, stdout[-1500:])
    assert detected[0]["t_s"] - AT_S <= latency_s, detected[0]


def test_a_gyro_bias_step_is_learned_and_reported(fault_run: tuple[int, str, dict]) -> None:
    _, stdout, summary = fault_run
    _, level, code = GYRO_CASE
    detected = [e for e in _events(summary, 5) if e["level"] == level and code in e["fault_codes"]]
    assert detected, (_events(summary, 5), stdout[-1500:])
    assert 0.0 <= detected[0]["t_s"] - GYRO_AT_S <= GYRO_LATENCY_S, detected[0]


def test_a_dead_rotor_is_critical_and_its_target_goes_to_another_unit(
    fault_run: tuple[int, str, dict],
) -> None:
    _, stdout, summary = fault_run
    critical = [e for e in _events(summary, 1) if e["level"] == "critical"]
    assert critical and "rotor_dead_1" in critical[0]["fault_codes"], _events(summary, 1)
    assert critical[0]["t_s"] - DEAD_AT_S <= 1.0 + 0.05  # 1 Hz health + the 8 ms windows
    t4 = next(t for t in summary["targets"] if t["target_id"] == "T4")  # vehicle 1's target
    assert 1 not in t4["arrivals_s"] and t4["arrivals_s"], t4


def test_every_target_is_reached_once_with_no_contact_or_crash(
    fault_run: tuple[int, str, dict],
) -> None:
    """Issue 9's integration: every target reached, zero contacts of any kind (vehicles,
    obstacles, map edge, a crash: all from the sim's truth), the dead rotor's descent gentle,
    and the ground robots, which have no fault, raise nothing."""
    code, stdout, summary = fault_run
    assert code == 0 and summary["success"], stdout[-2000:]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    assert summary["crashes"] == []
    for target in summary["targets"]:
        assert len(target["arrivals_s"]) == 1, target
    assert _events(summary, 7) == [] and _events(summary, 8) == []


def test_quadrotors_and_ground_robots_each_took_their_targets(
    fault_run: tuple[int, str, dict],
) -> None:
    """G7 and G8 are for the ground robots 7 and 8; the six T targets went to quadrotors (one
    each at first; the dead rotor's T4 then to another quadrotor), each agent its own
    process."""
    _, _, summary = fault_run
    by_target = {t["target_id"]: t["vehicle_ids"] for t in summary["targets"]}
    assert by_target["G7"] == [7] and by_target["G8"] == [8]
    for i in range(1, 7):
        assert set(by_target[f"T{i}"]) <= {1, 2, 3, 4, 5, 6}, by_target
    logs = {p.name for p in Path(summary["run_dir"]).glob("*.log")}
    assert {f"agent{i}.log" for i in range(1, 9)} <= logs

"""One real multi-process run (lockstep) per fault kind, injected into vehicle 1 while it
drives to its target: the fault is detected (which one, within what sim time), the health
level is the right one, the target is reassigned when the vehicle cannot go on, and every
target is still reached exactly once. Healthy vehicles raise nothing.

`make test` runs SHORT_KINDS across processes: a critical wheel fault with its reassignment, a
degraded estimator fault, and the two that central detects (a silent link, a killed agent).
The whole matrix (every kind, ~15 s of wall time each) is the campaign
tests/campaign/test_fault_matrix.py; each kind's detector is tested alone, in sim time, in
tests/agent/test_diagnosis.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.conftest import DEFAULT_SCENARIO, run_up

pytestmark = pytest.mark.integration
AT_S = 6.0  # vehicle 1 is on its way to T1 (assigned at 2 s, reached at ~15 s when healthy)

# kind -> (extra fields, expected level, codes of which one must show, latency bound s,
#          whether T1 must go to another unit)
CASES: dict[str, tuple[str, str, tuple[str, ...], float, bool]] = {
    "wheel_blocked": ('wheel = "right"', "critical", ("wheel_blocked_right",), 2.0, True),
    "motor_dead": (
        'wheel = "left"',
        "critical",
        ("wheel_blocked_left", "motor_dead_left"),
        3.0,
        True,
    ),
    "kidnap": ("dy_m = 0.5", "degraded", ("position_jump",), 1.0, False),
    "camera_dropout": ("duration_s = 3.0", "degraded", ("camera_stale",), 2.0, False),
    "camera_bias": ("dx_m = 0.1", "degraded", ("estimator_inconsistent",), 2.0, False),
    "encoder_noise": ("std_radps = 1.0", "degraded", ("estimator_inconsistent",), 10.0, False),
    "encoder_loss": ("", "critical", ("encoder_stale",), 1.0, True),
    "battery_drain": ("rate_per_s = 0.2", "critical", ("battery_critical",), 6.0, True),
    "wheel_radius": (
        'wheel = "left"\nscale = 1.5',
        "degraded",
        ("estimator_inconsistent", "wheel_slip_or_radius_left"),
        3.0,
        False,
    ),
    "link_drop": ("", "", (), 0.0, True),  # detected by central: no state for state_timeout_s
    "agent_killed": ("", "", (), 0.0, True),  # kill -9: detected by central: token gone
}


def _run(tmp_path: Path, kind: str, extra: str) -> tuple[int, str, dict]:
    scenario = tmp_path / f"{kind}.toml"
    scenario.write_text(
        DEFAULT_SCENARIO.read_text()
        + f'\n[[faults]]\nkind = "{kind}"\nvehicle = 1\nat_s = {AT_S}\n{extra}\n'
    )
    return run_up(scenario, tmp_path / "runs")


SHORT_KINDS = ("wheel_blocked", "camera_bias", "link_drop", "agent_killed")


@pytest.mark.parametrize("kind", SHORT_KINDS)
def test_fault_is_detected_and_every_target_still_reached_once(kind: str, tmp_path: Path) -> None:
    check_fault_run(kind, tmp_path)


def check_fault_run(kind: str, tmp_path: Path) -> None:
    """The run with `kind` injected, judged (AssertionError with the reason if it fails)."""
    extra, level, codes, latency_s, reassigned = CASES[kind]
    code, stdout, summary = _run(tmp_path, kind, extra)
    assert code == 0 and summary["success"], stdout[-2000:]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    for target in summary["targets"]:
        assert len(target["arrivals_s"]) == 1, target  # reached once, by one unit
        assert target["reach_error_m"] <= 0.2
    t1 = next(t for t in summary["targets"] if t["target_id"] == "T1")
    assert (t1["vehicle_ids"] != [1]) == reassigned, t1["vehicle_ids"]
    events = summary["health_events"]
    others = [e for e in events if e["vehicle_id"] != 1 and e["level"] != "ok"]
    assert others == [], "a healthy vehicle raised a fault"
    mine = [e for e in events if e["vehicle_id"] == 1 and e["level"] != "ok"]
    before = [e for e in mine if e["t_s"] < AT_S]
    assert before == [], "vehicle 1 raised a fault before it had one"
    if not level:
        return
    detected = [e for e in mine if e["level"] == level and set(codes) & set(e["fault_codes"])]
    assert detected, mine
    assert detected[0]["t_s"] - AT_S <= latency_s, detected[0]

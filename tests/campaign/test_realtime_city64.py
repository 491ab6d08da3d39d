"""64 agents in real time on a generated 40 m city, auction mode (issue 11, item 8): on this
2-core machine the agents fall behind their ticks. Required: zero false critical faults (no
fault is injected, so any critical one is false), the run holds real time or the late agents
say so (`overloaded`), and the mission completes. Prints the figures.

A campaign test (`make campaign`, pytest -m campaign): minutes of wall time on 2 cores.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.campaign.city64 import city_toml
from tests.integration.conftest import ROOT, read_summary

# campaign only, not "integration": a `-m integration` run must not pick it up
pytestmark = [pytest.mark.campaign, pytest.mark.timeout(2700)]
LATE_FRACTION = 0.1  # agent/health/deadlines.py DeadlineParams.late_fraction: overloaded above


def test_64_agents_in_real_time_on_a_city(tmp_path: Path) -> None:
    scenario = tmp_path / "city64.toml"
    scenario.write_text(city_toml())
    runs = ROOT / "runs" / "campaign" / tmp_path.name  # kept: the figures outlive the test
    before = set(runs.iterdir()) if runs.exists() else set()  # earlier runs' folders
    result = subprocess.run(
        [sys.executable, "-m", "central.cli", "up", str(scenario), "--realtime", "--quiet",
         "--runs-dir", str(runs), "--wall-timeout-s", "1800"],
        cwd=ROOT, capture_output=True, text=True, timeout=2400, start_new_session=True,
    )  # fmt: skip
    (run_dir,) = [p for p in set(runs.iterdir()) - before if p.is_dir() and not p.is_symlink()]
    print(f"\nrun folder: {run_dir}")
    summary = read_summary(run_dir)
    realtime = summary["realtime"]
    by_sim = realtime["by_sim"]
    late_agents = sorted(
        t["vehicle_id"] for t in by_sim if t["late"] > LATE_FRACTION * max(1, t["answered"])
    )
    p50 = sorted(t["latency_p50_ms"] for t in by_sim)
    p99 = sorted(t["latency_p99_ms"] for t in by_sim)
    figures = {
        "outcome": summary["outcome"],
        "sim_time_s": summary["sim_time_s"],
        "targets_reached": sum(1 for t in summary["targets"] if t["reached_s"] is not None),
        "targets": len(summary["targets"]),
        "critical_vehicles": realtime["critical_vehicles"],
        "overloaded_vehicles": len(realtime["overloaded_vehicles"]),
        "late_agents_by_sim": len(late_agents),
        "actuations": sum(t["answered"] for t in by_sim),
        "late": sum(t["late"] for t in by_sim),
        "missed": sum(t["missed"] for t in by_sim),
        "latency_p50_ms_median_agent": p50[len(p50) // 2] if p50 else None,
        "latency_p99_ms_median_agent": p99[len(p99) // 2] if p99 else None,
        "latency_p99_ms_worst_agent": p99[-1] if p99 else None,
        "vehicle_contacts": summary["vehicle_contact_count"],
        "collisions": summary["collisions"],
    }
    print("\n64-agent real-time city:", json.dumps(figures, indent=1))
    assert realtime["critical_vehicles"] == [], [
        e for e in summary["health_events"] if e["level"] == "critical"
    ]
    unsaid = sorted(set(late_agents) - set(realtime["overloaded_vehicles"]))
    assert unsaid == [], f"late by the sim's clock but never said overloaded: {unsaid}"
    assert result.returncode == 0 and summary["success"], result.stdout[-4000:]
    # the sim's truth: no contact of any kind, late duties or not
    assert summary["vehicle_contact_count"] == 0 and summary["collisions"] == 0, figures

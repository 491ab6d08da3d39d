"""The outcome line of `swarm up` (sim/report.py) counts late ticks by the run's pace: in real
time the actuations that came after their tick (the sim's per-agent measure), in lockstep the
ticks that started on the timeout. It said "0 late ticks" under a real-time run whose every
actuation was late (4 agents loaded 45 ms a 50 ms tick: 2990 of 2990)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

from messages.scenario import load_scenario
from sim.batch import BatchRun
from sim.report import Reporter

DEFAULT = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city_blocks.toml"


def outcome_line(realtime_by_sim: list[dict[str, Any]], lockstep_late: int) -> str:
    scenario, _ = load_scenario(DEFAULT)
    run = BatchRun(scenario)
    for _ in range(10):
        run.step()
    monitor = run.monitor
    summary = monitor.summary()
    summary["realtime"] = dict(summary["realtime"], by_sim=realtime_by_sim)
    summary["late_ticks"] = lockstep_late
    monitor.summary = lambda: summary  # type: ignore[method-assign]
    reporter = Reporter(scenario, Path("/tmp"), "tcp/127.0.0.1:1", "f", quiet=True)
    reporter.console = Console(record=True, width=400)
    reporter.summary(monitor, "success")
    return reporter.console.export_text().strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("by_sim", "lockstep_late", "said"),
    [
        ([], 3, "3 late ticks"),  # lockstep: the sim's timeouts
        (
            [
                {
                    "vehicle_id": v,
                    "answered": 10,
                    "late": late,
                    "missed": 0,
                    "latency_p50_ms": 60.0,
                    "latency_p99_ms": 90.0,
                }
                for v, late in ((1, 7), (2, 5))
            ],
            0,
            "12 late ticks",
        ),  # fmt: skip
    ],
)
def test_the_outcome_line_counts_late_ticks_by_the_pace(
    by_sim: list[dict[str, Any]], lockstep_late: int, said: str
) -> None:
    assert said in outcome_line(by_sim, lockstep_late)

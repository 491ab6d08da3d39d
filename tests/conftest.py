"""The suite's two phases (`make test`): most tests run on two workers (pytest-xdist, one
per core, a whole file to a worker), then the tests that run against the wall clock run
alone, one at a time, marked `realtime` here by file: real-time swarms and MAVLink links,
whose deadlines another worker's load would make them miss (a late tick is what they judge,
so it must be theirs). Lockstep and batch runs are judged in sim time and do not care, nor do
the autopilot emulator's own tests that step it by hand (sim/test_autopilot_flight.py) or
read the launcher's flags (sim/test_launcher_mavlink.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

TESTS = Path(__file__).parent
REALTIME_FILES = frozenset(
    {
        "agent/test_autopilot_agent.py",
        "agent/test_autopilot_ground.py",
        "agent/test_late_ticks.py",
        "agent/test_mavlink_link.py",
        "deploy/test_service_start.py",
        "deploy/test_vehicle_router.py",
        "integration/test_autopilot_link.py",
        "integration/test_mavlink_up.py",
        "integration/test_operator.py",
        "integration/test_partition.py",
        "integration/test_realtime_health.py",
        "integration/test_robustness.py",
        "integration/test_security.py",
        "integration/test_shutdown.py",
        "integration/test_stream_qos.py",
        "integration/test_sitl.py",
        "integration/test_supervision.py",
        "sim/test_autopilot.py",
        "sim/test_autopilot_signing.py",
    }
)


# The files that take the longest (minutes of wall time, `pytest --durations`), started
# first: each worker takes whole files in the order collected, so a long one left to the end
# runs alone on one core while the other worker waits (longest processing time first).
LONGEST_FIRST = (
    "faults/test_quad_fault_runs.py",
    "integration/test_central_restart.py",
    "sim/test_shipped_scenarios.py",
    "integration/test_avoidance.py",
    "integration/test_forged_input.py",
    "faults/test_faults.py",
    "integration/test_many_targets.py",
    "sim/test_batch_quad.py",
)


def _relative(item: pytest.Item) -> str | None:
    path = Path(str(item.fspath))
    return path.relative_to(TESTS).as_posix() if path.is_relative_to(TESTS) else None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if _relative(item) in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(_relative(item) or "", len(rank)))  # stable


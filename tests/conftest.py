"""The suite's phases (`make test`): most tests run on two workers (pytest-xdist, one per
core, a whole file to a worker) at nice 19; beside them, the tests that run against the wall
clock, marked `realtime` here by file (real-time swarms and MAVLink links), one at a time at
normal priority, so that the scheduler gives them a core whenever they want one; last the one
file that judges late ticks across processes under deliberate load, marked `solo`, alone.

Two real-time tests at a time, at the same priority, took 173-219 s instead of about 350 s
(they wait on the clock most of the time: 0.9 of a core on average), but one run in five
failed: a six-quadrotor MAVLink swarm in real time beside the TLS router test (963 late ticks,
no target reached) and that router test's tokens late. So they stay one at a time; beside the
sim-time tests they lose nothing, because those yield the CPU to them (nice 19: a weight of 15
against 1024). Lockstep and batch runs are judged in sim time and do not care how slowly they
run, nor do the autopilot emulator's own tests that step it by hand
(sim/test_autopilot_flight.py) or read the launcher's flags (sim/test_launcher_mavlink.py)."""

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
        "integration/test_drive.py",
        "integration/test_geofence.py",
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


# Alone, after the rest (Makefile): the late ticks of its own processes under deliberate load;
# and the ACL matrices, whose liveliness tokens over TLS once took more than 10 s to arrive
# with the sim-time tests running beside (not seen alone, nor in 9 runs beside a lockstep swarm)
SOLO_FILES = frozenset({"integration/test_realtime_health.py", "integration/test_security.py"})


# The files that take the longest (minutes of wall time, `pytest --durations`), started
# first: each worker takes whole files in the order collected, so a long one left to the end
# runs alone on one core while the other worker waits (longest processing time first).
LONGEST_FIRST = (
    "faults/test_quad_fault_runs.py",
    "integration/test_chaos_short.py",
    "integration/test_central_restart.py",
    "sim/test_shipped_scenarios.py",
    "integration/test_avoidance.py",
    "integration/test_forged_input.py",
    "faults/test_faults.py",
    "integration/test_many_targets.py",
    "integration/test_fuzz.py",
    "sim/test_batch_quad.py",
    # the real-time phase's
    "integration/test_mavlink_up.py",
    "integration/test_operator.py",
    "integration/test_partition.py",
    "integration/test_autopilot_link.py",
    "deploy/test_service_start.py",
    "integration/test_robustness.py",
    "integration/test_supervision.py",
)


def _relative(item: pytest.Item) -> str | None:
    path = Path(str(item.fspath))
    return path.relative_to(TESTS).as_posix() if path.is_relative_to(TESTS) else None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if _relative(item) in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
        if _relative(item) in SOLO_FILES:
            item.add_marker(pytest.mark.solo)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(_relative(item) or "", len(rank)))  # stable


"""`swarm hold|land|resume|release VEHICLE...|--all`: order vehicles at run time, through
central, confirmed from central's status (the vehicle's mode).

hold: the vehicle stops where it is and keeps its task; central leaves it out of allocation.
land: it drops its task, which central gives to the others, and lands (a ground robot stops
    with its actuators off); it stays out of allocation.
resume: a held vehicle goes on with the task it kept; a landed one (or one held without a
    task) is released.
release: it drops any task (given back to the others) and is free for allocation again.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence

import zenoh

from central.operator_cli import (
    CONFIRMED,
    NOT_CONFIRMED,
    REFUSED,
    add_common_args,
    fail,
    request_header,
    status_of,
    submit,
    wait_for,
)
from central.status import resolve_connection
from messages.argtypes import number
from messages.central import CentralStatus, VehicleEntry
from messages.keys import Keys
from messages.operator import VehicleAction, VehicleOrder
from messages.transport import run_client
from messages.vehicle import Mode

CONFIRM_TIMEOUT_S = 10.0  # the order travels, is acknowledged and shows in the next state
vehicle_id = number(int, 1, 9999)
STOPPED = (Mode.HOLDING, Mode.LANDED, Mode.DRIVEN)

SUMMARY: dict[str, str] = {
    "hold": "stop where it is and keep its task; central leaves it out of allocation. "
    "Confirmed when central's status shows it holding.",
    "land": "drop its task (central gives it to the others) and land; a ground robot stops "
    "with its actuators off. Confirmed when central's status shows it landed.",
    "resume": "a held vehicle goes on with the task it kept; a landed one, or one held "
    "without a task, is released. Confirmed when it is neither holding nor landed.",
    "release": "drop any task (given back to the others) and be free for allocation again. "
    "Confirmed when central no longer withholds it and it is neither holding nor landed.",
}


def effect(action: str) -> Callable[[VehicleEntry], bool]:
    """What central's status shows of a vehicle once the order has taken effect."""
    if action == "hold":
        return lambda v: v.operator == "hold" and v.mode is Mode.HOLDING
    if action == "land":
        return lambda v: v.operator == "land" and v.mode is Mode.LANDED
    if action == "drive":
        return lambda v: v.operator == "drive" and v.mode is Mode.DRIVEN
    return lambda v: v.operator == "" and v.mode not in STOPPED


def build_parser(action: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f"swarm {action}",
        description=f"Order vehicles of a running swarm to {action}: {SUMMARY[action]}",
    )
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "vehicles", type=vehicle_id, nargs="*", default=[], metavar="VEHICLE", help="vehicle ids"
    )
    which.add_argument(
        "--all",
        action="store_true",
        help="every live vehicle"
        + (" that the operator holds or landed" if action == "resume" else ""),
    )
    add_common_args(parser, CONFIRM_TIMEOUT_S)
    return parser


def run(action: VehicleAction, argv: Sequence[str] | None = None) -> int:
    args = build_parser(action).parse_args(argv)
    if not args.vehicles and not args.all:
        build_parser(action).error("name a VEHICLE or give --all")
    resolve_connection(args)
    return run_client(
        action, args, lambda session, keys: order_vehicles(session, keys, action, args)
    )


def hold(argv: Sequence[str] | None = None) -> int:
    return run("hold", argv)


def land(argv: Sequence[str] | None = None) -> int:
    return run("land", argv)


def resume(argv: Sequence[str] | None = None) -> int:
    return run("resume", argv)


def release(argv: Sequence[str] | None = None) -> int:
    return run("release", argv)


def order_vehicles(
    session: zenoh.Session, keys: Keys, action: VehicleAction, args: argparse.Namespace
) -> int:
    """Send the order for args.vehicles (empty: --all) and wait args.timeout_s for central's
    status to show it; print each vehicle's mode; the exit code (operator_cli)."""
    before = status_of(session, keys.central_status)
    if before is None:
        return fail(action, f"central (fleet {args.fleet!r}) did not answer", NOT_CONFIRMED)
    header = request_header(action)
    message = VehicleOrder(header=header, action=action, vehicle_ids=tuple(args.vehicles))
    status, record = submit(session, keys.central_orders, keys.central_status, message, header)
    if record is None:
        return fail(action, "central did not take the order", NOT_CONFIRMED)
    if record.refused:
        return fail(action, f"central refused it: {record.refused}", REFUSED)
    chosen = sorted(set(args.vehicles)) or _all_of(before, action)
    shows = effect(action)

    def done(now: CentralStatus) -> bool:
        rows = {v.vehicle_id: v for v in now.vehicles}
        return all(v in rows and shows(rows[v]) for v in chosen)

    ok, last = wait_for(session, keys.central_status, done, args.timeout_s, status)
    rows = {v.vehicle_id: v for v in last.vehicles} if last is not None else {}
    for vehicle in chosen:
        row = rows.get(vehicle)
        mode = row.mode.value if row is not None else "unknown"
        task = f", task {row.task_id}" if row is not None and row.task_id else ""
        print(f"central: vehicle {vehicle} {mode}{task}")
    if not ok:
        late = [v for v in chosen if v not in rows or not shows(rows[v])]
        return fail(
            action,
            f"vehicles {late} did not show the {action} within {args.timeout_s:g} s",
            NOT_CONFIRMED,
        )
    return CONFIRMED


def _all_of(status: CentralStatus, action: str) -> list[int]:
    """The vehicles `--all` names, as central applies it (resume: the withheld ones)."""
    live = [v for v in status.vehicles if v.alive]
    if action == "resume":
        live = [v for v in live if v.operator]
    return sorted(v.vehicle_id for v in live)

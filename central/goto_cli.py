"""`swarm goto --vehicle N X Y`: send one vehicle to a point at run time, through central.

Central receives it as a target for that vehicle alone (like a scenario target with
`for_vehicles = [N]`), gives it to the vehicle as soon as it is free, whatever the
coordination mode, and leaves it out of every other allocation. The command is repeated until
central's status shows the target, then confirmed once the vehicle has it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence

import zenoh

from central.operator_cli import request_header
from central.status import OPERATOR_CONNECT_TIMEOUT_S, resolve_connection
from messages.central import AddTarget, CentralStatus, TargetEntry
from messages.codec import encode
from messages.keys import Keys
from messages.transport import add_connection_args, query_one, run_client

ATTEMPTS = 10  # a put can be lost while links settle: send until central's status shows it
ASSIGNED_WAIT_S = 10.0  # then wait this long for the vehicle to be given it


def finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def vehicle_id(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 9999:
        raise argparse.ArgumentTypeError(f"vehicle ids are 1..9999, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm goto",
        description="Send one vehicle to a point (world frame, metres). Central gives it to "
        "that vehicle as soon as the vehicle is free, whatever the coordination mode.",
    )
    parser.add_argument("--vehicle", type=vehicle_id, required=True, metavar="N")
    parser.add_argument("x_m", type=finite, metavar="X", help="x of the point, metres")
    parser.add_argument("y_m", type=finite, metavar="Y", help="y of the point, metres")
    parser.add_argument("--id", help="the target's id (default: goto-N-<time>)")
    parser.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
    add_connection_args(parser, OPERATOR_CONNECT_TIMEOUT_S)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    resolve_connection(args)
    return run_client("goto", args, lambda session, keys: _send(session, keys, args))


def _entry(session: zenoh.Session, keys: Keys, target_id: str) -> TargetEntry | None:
    status = query_one(session, keys.central_status, CentralStatus, 2.0)
    if status is None:
        return None
    return next((t for t in status.targets if t.target_id == target_id), None)


def _send(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    target_id = args.id or f"goto-{args.vehicle}-{int(time.time()) % 100000}"
    message = AddTarget(
        header=request_header("goto"),  # central applies it once, however often it is sent
        target_id=target_id,
        x_m=args.x_m,
        y_m=args.y_m,
        for_vehicles=(args.vehicle,),
    )
    entry = None
    for _ in range(ATTEMPTS):
        session.put(keys.central_targets, encode(message))
        time.sleep(0.2)
        entry = _entry(session, keys, target_id)
        if entry is not None:
            break
    if entry is None:
        print(
            f"swarm goto: central (fleet {args.fleet!r}) did not take the target", file=sys.stderr
        )
        return 1
    deadline = time.monotonic() + ASSIGNED_WAIT_S
    while entry is not None and entry.vehicle_id != args.vehicle and time.monotonic() < deadline:
        time.sleep(0.2)
        entry = _entry(session, keys, target_id)
    if entry is not None and entry.vehicle_id == args.vehicle:
        print(f"central: target {target_id} ({args.x_m:g}, {args.y_m:g}) -> vehicle {args.vehicle}")
        return 0
    print(
        f"central: target {target_id} ({args.x_m:g}, {args.y_m:g}) waits for vehicle "
        f"{args.vehicle} to be free",
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

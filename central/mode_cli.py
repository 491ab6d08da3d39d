"""`swarm mode [MODE] [--objective minsum|minmax] [--reaction closest|zones|none]`: switch
central's coordination, and its reaction to free agents, at run time."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import get_args

import zenoh

from central.status import OPERATOR_CONNECT_TIMEOUT_S, resolve_connection
from messages.central import (
    CentralStatus,
    CoordinationMode,
    ObjectiveName,
    ReactionName,
    SetMode,
)
from messages.codec import encode
from messages.header import Header
from messages.keys import Keys
from messages.transport import add_connection_args, query_one, run_client

ATTEMPTS = 10  # a put can be lost while links settle: send until central's status shows it


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm mode",
        description="Switch central's coordination mode: closest (each target to the closest "
        "free unit), auction (one target per unit, every known target re-allocated when one "
        "appears), routes (many targets per unit, the improved auction), auto (by the counts); "
        "and, with --reaction, what it does when a free agent is confirmed. Repeats until "
        "central's status confirms the switch.",
    )
    parser.add_argument(
        "mode",
        nargs="?",
        choices=get_args(CoordinationMode),
        help="the coordination mode (default: central's current one)",
    )
    parser.add_argument(
        "--objective",
        choices=("minsum", "minmax"),
        default=None,
        help="for auction and routes: total length or longest route (default: minsum with a "
        "MODE, else central's current one)",
    )
    parser.add_argument(
        "--reaction",
        choices=get_args(ReactionName),
        help="to a confirmed free agent (paper II.C.4): closest, the closest idle unit by path "
        "follows it and the others re-divide the area (a); zones, the zones stay fixed and "
        "their owners follow it, handing it over at each border (b; needs [central] "
        "surveillance); none, nobody follows",
    )
    parser.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
    add_connection_args(parser, OPERATOR_CONNECT_TIMEOUT_S)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.mode is None and args.objective is None and args.reaction is None:
        parser.error("give a MODE, --objective or --reaction")
    resolve_connection(args)
    return run_client("mode", args, lambda session, keys: _switch(session, keys, args))


def _switch(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    mode, objective = args.mode, args.objective
    if mode is None:  # keep central's coordination: read it first
        status = _status(session, keys)
        if status is None:
            print(f"swarm mode: no status from central (fleet {args.fleet!r})", file=sys.stderr)
            return 1
        mode, objective = status.mode, objective or status.objective
    wanted: tuple[CoordinationMode, ObjectiveName] = (mode, objective or "minsum")
    message = SetMode(
        header=Header(stamp_ns=0, sender="operator/mode", seq=0),
        mode=wanted[0],
        objective=wanted[1],
        reaction=args.reaction,
    )
    for _ in range(ATTEMPTS):
        session.put(keys.central_command, encode(message))
        time.sleep(0.2)
        status = query_one(session, keys.central_status, CentralStatus, 2.0)
        if status is None:
            continue
        if args.reaction is not None and status.reaction != args.reaction:
            refused = [w for w in status.warnings if f"reaction {args.reaction} refused" in w]
            if refused:
                print(f"swarm mode: {refused[-1]}", file=sys.stderr)
                return 1
            continue
        if (status.mode, status.objective) == wanted:
            reaction = f", reaction {status.reaction}" if status.reaction else ""
            print(f"central: coordination {status.mode}, objective {status.objective}{reaction}")
            return 0
    print(f"swarm mode: central (fleet {args.fleet!r}) did not confirm the switch", file=sys.stderr)
    return 1


def _status(session: zenoh.Session, keys: Keys) -> CentralStatus | None:
    for _ in range(ATTEMPTS):
        status = query_one(session, keys.central_status, CentralStatus, 2.0)
        if status is not None:
            return status
    return None


if __name__ == "__main__":
    sys.exit(main())

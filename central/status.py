"""`swarm status`: the vehicles and targets of a running swarm, from central's queryable."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import zenoh
from rich.console import Console
from rich.table import Table

from messages.central import CentralStatus
from messages.codec import to_json
from messages.keys import Keys
from messages.transport import add_connection_args, query_one, run_client

LATEST_RUN = Path("runs") / "latest"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm status",
        description="Show the vehicles and targets of a running swarm. Without --connect, it "
        "reads the endpoint and fleet of the newest `swarm up` run from runs/latest.",
    )
    parser.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
    parser.add_argument("--json", action="store_true", help="print central's status as JSON")
    parser.add_argument("--timeout-s", type=float, default=2.0, help="query timeout (default 2)")
    add_connection_args(parser)
    return parser


def resolve_connection(args: argparse.Namespace) -> None:
    """Fill --connect/--fleet from a run folder's connection.json when not given."""
    run = args.run or (LATEST_RUN if args.connect is None and LATEST_RUN.exists() else None)
    if run is None:
        return
    try:
        info = json.loads((Path(run) / "connection.json").read_text())
    except (OSError, ValueError) as err:
        raise SystemExit(f"swarm status: cannot read {run}/connection.json: {err}") from None
    args.connect = args.connect or [info["endpoint"]]
    if args.fleet == "default":
        args.fleet = info["fleet"]


def render(status: CentralStatus, console: Console) -> None:
    vehicles = Table(title="vehicles")
    for column in ("id", "alive", "x m", "y m", "yaw deg", "mode", "task", "health", "seen s"):
        vehicles.add_column(column)
    for v in status.vehicles:
        vehicles.add_row(
            str(v.vehicle_id),
            "yes" if v.alive else "NO",
            _num(v.x_m),
            _num(v.y_m),
            _num(math.degrees(v.yaw_rad), 0),
            v.mode.value,
            v.task_id or "-",
            v.health.value,
            _num(v.last_seen_ns / 1e9, 1),
        )
    targets = Table(title="targets")
    for column in ("id", "x m", "y m", "status", "unit", "seen s", "reached s"):
        targets.add_column(column)
    for t in status.targets:
        targets.add_row(
            t.target_id,
            _num(t.x_m),
            _num(t.y_m),
            t.status,
            str(t.vehicle_id or "-"),
            _num(t.seen_ns / 1e9, 1),
            _num(t.reached_ns / 1e9, 1) if t.reached_ns else "-",
        )
    console.print(vehicles)
    console.print(targets)
    console.print(
        f"sim time {status.header.stamp_ns / 1e9:.1f} s; coordination "
        f"{status.mode}, objective {status.objective}"
    )


def _num(value: float, digits: int = 2) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    resolve_connection(args)
    return run_client("status", args, lambda session, keys: _show(session, keys, args))


def _show(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    status = query_one(session, keys.central_status, CentralStatus, args.timeout_s)
    if status is None:
        print(
            f"swarm status: central did not answer on {keys.central_status} "
            f"(fleet {args.fleet!r}); is the swarm running?",
            file=sys.stderr,
        )
        return 1
    if args.json:
        print(to_json(status).decode())
    else:
        render(status, Console())
    return 0


if __name__ == "__main__":
    sys.exit(main())

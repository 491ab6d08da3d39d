"""`swarm fence set|clear`: the geofence of a running swarm (issue 13, item 4), through central,
confirmed from central's status: the new fence's version acknowledged by every live vehicle.

    swarm fence set --keep-out 3,1 4,2 3,3 2,2 [--keep-out ...] [--keep-in X,Y X,Y X,Y ...]
    swarm fence set --file fence.toml      (its [geofence] table, as in a scenario)
    swarm fence clear

The fence replaces the one in force (the scenario's, or the last one set); `clear` removes
every zone. Each agent rebuilds its planning map with it and plans its leg again. Refused (exit
2, with central's reason) when a polygon is not simple or leaves the map, or a live vehicle
stands inside a keep-out zone. Exit codes as the other operator
commands: 0 confirmed, 1 no answer or not acknowledged in time, 2 refused.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path

import msgspec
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
from messages.central import CentralStatus
from messages.fence import MAX_VERTICES, GeofenceSpec, KeepOutZone, SetGeofence, polygon_problem
from messages.keys import Keys
from messages.transport import run_client

CONFIRM_TIMEOUT_S = 15.0  # central resends it every second until every live vehicle has it


def vertex(text: str) -> tuple[float, float]:
    """An `X,Y` vertex (m, world frame), finite."""
    parts = text.split(",")
    try:
        x_m, y_m = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a vertex X,Y (metres)") from None
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise argparse.ArgumentTypeError(f"{text!r}: a vertex must be finite")
    return x_m, y_m


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm fence",
        description="Set or clear the geofence of a running swarm: a keep-in polygon and "
        "keep-out zones that every vehicle's planner treats as obstacles. Confirmed when "
        "every live vehicle has acknowledged the new fence's version in central's status.",
    )
    parser.add_argument("action", choices=("set", "clear"), help="set a fence, or clear it")
    parser.add_argument(
        "--keep-out",
        type=vertex,
        nargs="+",
        action="append",
        default=[],
        metavar="X,Y",
        help="a keep-out polygon's vertices (m; 3 or more; repeat for more zones)",
    )
    parser.add_argument(
        "--keep-in", type=vertex, nargs="+", metavar="X,Y", help="the keep-in polygon (m)"
    )
    parser.add_argument(
        "--file", help="a TOML file whose [geofence] table is the fence (as in a scenario)"
    )
    add_common_args(parser, CONFIRM_TIMEOUT_S)
    return parser


def fence_of(args: argparse.Namespace) -> GeofenceSpec:
    """The fence the arguments give; ValueError naming the problem."""
    if args.action == "clear":
        if args.keep_out or args.keep_in or args.file:
            raise ValueError("clear takes no zones")
        return GeofenceSpec()
    if args.file:
        if args.keep_out or args.keep_in:
            raise ValueError("give --file or the zones, not both")
        try:
            table = tomllib.loads(Path(args.file).read_text()).get("geofence", {})
            fence = msgspec.convert(table, GeofenceSpec)
        except (OSError, tomllib.TOMLDecodeError, msgspec.ValidationError) as err:
            raise ValueError(f"{args.file}: {err}") from None
    else:
        zones = tuple(KeepOutZone(polygon_m=tuple(p)) for p in args.keep_out)
        fence = GeofenceSpec(keep_in_m=tuple(args.keep_in or ()), keep_out=zones)
    if not fence.active:
        raise ValueError("set needs a --keep-out, a --keep-in or a --file with a [geofence]")
    named = [("keep-in", fence.keep_in_m)] if fence.keep_in_m else []
    named += [(f"keep-out {k}", z.polygon_m) for k, z in enumerate(fence.keep_out)]
    for name, polygon in named:
        if len(polygon) > MAX_VERTICES or (found := polygon_problem(polygon)) is not None:
            raise ValueError(f"{name}: {found or f'more than {MAX_VERTICES} vertices'}")
    return fence


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        fence = fence_of(args)
    except ValueError as err:
        parser.error(str(err))
    resolve_connection(args)
    return run_client("fence", args, lambda session, keys: _set(session, keys, fence, args))


def _set(session: zenoh.Session, keys: Keys, fence: GeofenceSpec, args: argparse.Namespace) -> int:
    before = status_of(session, keys.central_status)
    if before is None:
        return fail("fence", f"central (fleet {args.fleet!r}) did not answer", NOT_CONFIRMED)
    header = request_header("fence")
    message = SetGeofence(header=header, fence=fence)
    status, record = submit(session, keys.central_fence, keys.central_status, message, header)
    if record is None or status is None:
        return fail("fence", "central did not take the fence", NOT_CONFIRMED)
    if record.refused:
        return fail("fence", f"central refused it: {record.refused}", REFUSED)
    version = status.fence_version

    def lacking(now: CentralStatus) -> list[int]:
        return [v.vehicle_id for v in now.vehicles if v.alive and v.fence_version < version]

    ok, last = wait_for(session, keys.central_status, lambda s: not lacking(s), args.timeout_s)
    live = [v.vehicle_id for v in (last or status).vehicles if v.alive]
    if not ok:
        late = lacking(last or status)
        return fail(
            "fence",
            f"version {version}: vehicles {late} did not acknowledge it in {args.timeout_s:g} s",
            NOT_CONFIRMED,
        )
    print(f"central: geofence version {version} ({record.request}), acknowledged by {live}")
    return CONFIRMED


if __name__ == "__main__":
    sys.exit(main())

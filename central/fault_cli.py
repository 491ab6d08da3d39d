"""`swarm fault inject KIND --vehicle N ...` and `swarm fault list`: fault injection at run time."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import zenoh
from rich.console import Console
from rich.table import Table

from central.status import resolve_connection
from messages.codec import encode
from messages.header import Header
from messages.keys import Keys
from messages.scenario import FAULT_KINDS, FaultSpec
from messages.sim import FaultList, InjectFault
from messages.transport import add_connection_args, query_one, run_client

ATTEMPTS = 10  # a put can be lost while links settle: send until the sim lists the fault


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm fault", description="Inject faults into a running swarm's sim."
    )
    sub = parser.add_subparsers(dest="action", required=True)
    inject = sub.add_parser("inject", help="inject a fault into one vehicle")
    inject.add_argument("kind", choices=FAULT_KINDS, help="what fails (see the scenario docs)")
    inject.add_argument("--vehicle", type=int, required=True)
    inject.add_argument(
        "--in",
        dest="in_s",
        type=float,
        default=0.0,
        metavar="S",
        help="start S seconds of sim time from now (default 0)",
    )
    inject.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="sim seconds it lasts (default 0: to the end)",
    )
    inject.add_argument("--wheel", choices=("left", "right"), default="left")
    inject.add_argument("--scale", type=float, default=1.5, help="wheel_radius: radius factor")
    inject.add_argument("--dx", type=float, default=0.0, help="kidnap/camera_bias: x offset (m)")
    inject.add_argument("--dy", type=float, default=0.0, help="kidnap/camera_bias: y offset (m)")
    inject.add_argument("--std", type=float, default=0.5, help="encoder_noise: std (rad/s)")
    inject.add_argument(
        "--rate", type=float, default=0.01, help="battery_drain: charge lost per second"
    )
    inject.add_argument(
        "--delay", type=float, default=0.0, help="neighbour_link: delay of what it hears (s)"
    )
    inject.add_argument(
        "--drop", type=float, default=0.0, help="neighbour_link: fraction of it lost (0..1)"
    )
    sub.add_parser("list", help="the faults scheduled and injected, and which are in force")
    for command in sub.choices.values():
        command.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
        add_connection_args(command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    resolve_connection(args)
    return run_client("fault", args, lambda session, keys: _act(session, keys, args))


def _act(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    listing = f"{keys.faults}/list"
    before = query_one(session, listing, FaultList, 2.0)
    if before is None:
        print(f"swarm fault: the sim (fleet {args.fleet!r}) did not answer", file=sys.stderr)
        return 1
    if args.action == "list":
        _render(before)
        return 0
    fault = FaultSpec(
        kind=args.kind,
        vehicle=args.vehicle,
        at_s=args.in_s,
        duration_s=args.duration,
        wheel=args.wheel,
        scale=args.scale,
        dx_m=args.dx,
        dy_m=args.dy,
        std_radps=args.std,
        rate_per_s=args.rate,
        delay_s=args.delay,
        drop_fraction=args.drop,
    )
    message = InjectFault(header=Header(stamp_ns=0, sender="cli/fault", seq=0), fault=fault)
    for _ in range(ATTEMPTS):
        session.put(keys.faults, encode(message))
        time.sleep(0.2)
        after = query_one(session, listing, FaultList, 2.0)
        if after is not None and len(after.faults) > len(before.faults):
            print(
                f"injected {args.kind} into vehicle {args.vehicle} at t="
                f"{after.faults[-1].at_s:.2f} s"
            )
            return 0
    print("swarm fault: the sim did not confirm the fault", file=sys.stderr)
    return 1


def _render(listing: FaultList) -> None:
    table = Table(title=f"faults at t={listing.header.stamp_ns / 1e9:.1f} s")
    for column in ("kind", "vehicle", "from s", "for s", "detail", "in force"):
        table.add_column(column)
    for fault, active in zip(listing.faults, listing.active, strict=True):
        detail = {
            "wheel_radius": f"{fault.wheel} x{fault.scale}",
            "wheel_blocked": fault.wheel,
            "motor_dead": fault.wheel,
            "kidnap": f"({fault.dx_m}, {fault.dy_m}) m",
            "camera_bias": f"({fault.dx_m}, {fault.dy_m}) m",
            "encoder_noise": f"{fault.std_radps} rad/s",
            "battery_drain": f"{fault.rate_per_s}/s",
            "neighbour_link": f"{fault.delay_s} s late, {fault.drop_fraction:.0%} lost",
        }.get(fault.kind, "")
        table.add_row(
            fault.kind,
            str(fault.vehicle),
            f"{fault.at_s:.2f}",
            f"{fault.duration_s:.2f}" if fault.duration_s else "to the end",
            detail,
            "yes" if active else "no",
        )
    Console().print(table)


if __name__ == "__main__":
    sys.exit(main())

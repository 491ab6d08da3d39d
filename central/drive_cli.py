"""`swarm drive VEHICLE`: drive one vehicle by hand from the keyboard.

Central is ordered to give the vehicle's task back to the others and to leave it out of
allocation (order "drive", confirmed when its status shows the vehicle `driven`); then the
keys (central/drive_keys.py) become ManualControl setpoints on vehicle/{vid}/manual, sent at
--rate-hz while a key came within --deadman-s. Once no key has come for that long nothing is
sent, and the vehicle's dead-man holds it after --deadman-s more of its own time. q (or the
end of stdin, or Ctrl-C) quits with a `hold`: the vehicle stays held by the operator until
`swarm release` or `swarm resume`. The keys come from the terminal, unbuffered and unechoed
(restored on exit), or from stdin as it is when it is not a terminal (a pipe: tests).
"""

from __future__ import annotations

import argparse
import math
import os
import queue
import sys
import termios
import threading
import time
import tty
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import zenoh

from central.drive_keys import HELP, QUIT, DriveRates, Keyboard, Setpoint
from central.operator_cli import CONFIRMED, add_common_args
from central.order_cli import CONFIRM_TIMEOUT_S, order_vehicles, vehicle_id
from central.status import resolve_connection
from messages.argtypes import number
from messages.header import Header
from messages.keys import Keys
from messages.operator import (
    DEADMAN_MAX_S,
    DEADMAN_MIN_S,
    MANUAL_SPEED_MPS,
    MANUAL_YAW_RATE_RADPS,
    ManualControl,
    VehicleAction,
)
from messages.sim import Clock
from messages.transport import Shell, run_client
from messages.vehicle import VehicleState

END = ""  # the reader's mark for the end of stdin


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm drive",
        description="Drive one vehicle of a running swarm by hand: central gives its task to "
        "the others and leaves it out of allocation until `swarm release` or `swarm resume`; "
        f"it holds once no key has come for the dead-man time. {HELP}.",
    )
    parser.add_argument("vehicle", type=vehicle_id, metavar="VEHICLE", help="vehicle id")
    speed = number(float, 0.0, MANUAL_SPEED_MPS, low_open=True)
    parser.add_argument("--speed-mps", type=speed, default=0.2, metavar="V",
                        help="w/s: forward/back speed (m/s; clipped to the vehicle's; "
                        "default 0.2)")
    rate = number(float, 0.0, MANUAL_YAW_RATE_RADPS, low_open=True)
    parser.add_argument("--yaw-rate-radps", type=rate, default=1.0, metavar="W",
                        help="a/d: turn rate (rad/s; default 1.0)")
    parser.add_argument("--climb-mps", type=speed, default=0.5, metavar="C",
                        help="r/f: climb/descend (m/s, quadrotors; default 0.5)")
    parser.add_argument("--deadman-s", type=number(float, DEADMAN_MIN_S, DEADMAN_MAX_S),
                        default=0.5, metavar="T",
                        help="a key's value stands this long; the vehicle holds once no "
                        "setpoint has come for this long (s, sim time; default 0.5)")
    parser.add_argument("--rate-hz", type=number(float, 1.0, 50.0), default=10.0, metavar="HZ",
                        help="setpoints per second while a key is down (default 10)")
    add_common_args(parser, CONFIRM_TIMEOUT_S)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    resolve_connection(args)
    return run_client("drive", args, lambda session, keys: _drive(session, keys, args))


def _order(
    session: zenoh.Session, keys: Keys, action: VehicleAction, args: argparse.Namespace
) -> int:
    """Order this one vehicle (drive, or hold on quit), confirmed as `swarm hold` does."""
    order = argparse.Namespace(
        vehicles=[args.vehicle], fleet=args.fleet, timeout_s=args.timeout_s
    )
    return order_vehicles(session, keys, action, order)


def _drive(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    code = _order(session, keys, "drive", args)
    if code != CONFIRMED:
        return code
    print(f"swarm drive: vehicle {args.vehicle} driven by hand; {HELP}", flush=True)
    shell = Shell(session, keys, "operator", f"drive-{os.getpid()}")
    shell.subscribe(keys.clock, Clock)
    shell.subscribe(keys.state(args.vehicle), VehicleState)
    try:
        with _keys_from(sys.stdin) as keys_in:
            _loop(shell, keys, args, keys_in)
    except KeyboardInterrupt:
        pass
    finally:
        shell.close()
    print("\nswarm drive: quit; the vehicle holds", flush=True)
    return _order(session, keys, "hold", args)


def _loop(
    shell: Shell, keys: Keys, args: argparse.Namespace, keys_in: queue.SimpleQueue[str]
) -> None:
    """Keys to setpoints at args.rate_hz until q or the end of stdin."""
    keyboard = Keyboard(
        DriveRates(args.speed_mps, args.yaw_rate_radps, args.climb_mps, args.deadman_s)
    )
    sender, seq, clock_ns = f"operator/drive/{os.getpid()}", 0, 0
    view = StatusLine(sys.stdout.isatty())
    period_s = 1.0 / args.rate_hz
    while True:
        now_s = time.monotonic()
        while not keys_in.empty():
            key = keys_in.get()
            if key in (END, QUIT):
                return
            keyboard.press(key, now_s)
        while not shell.inbox.empty():
            message = shell.inbox.get().message
            if isinstance(message, Clock):
                clock_ns = max(clock_ns, message.header.stamp_ns)
            elif isinstance(message, VehicleState):
                view.state(message)
        setpoint = keyboard.setpoint(now_s)
        if setpoint is not None:
            seq += 1
            header = Header(stamp_ns=clock_ns, sender=sender, seq=seq)
            shell.publish(keys.manual(args.vehicle), manual(header, args, setpoint))
        view.show(setpoint, now_s)
        time.sleep(period_s)


def manual(header: Header, args: argparse.Namespace, setpoint: Setpoint) -> ManualControl:
    return ManualControl(
        header=header,
        vehicle_id=args.vehicle,
        forward_mps=setpoint.forward_mps,
        yaw_rate_radps=setpoint.yaw_rate_radps,
        climb_mps=setpoint.climb_mps,
        deadman_s=args.deadman_s,
    )


class StatusLine:
    """One line: the vehicle's estimated pose and speed (from its states) and the setpoint;
    redrawn in place on a terminal, else printed once a second."""

    def __init__(self, in_place: bool) -> None:
        self.in_place, self.speed_mps = in_place, 0.0
        self.printed_s = -math.inf
        self.newest_state: VehicleState | None = None

    def state(self, state: VehicleState) -> None:
        old = self.newest_state
        if old is not None and state.header.stamp_ns > old.header.stamp_ns:
            dt_s = (state.header.stamp_ns - old.header.stamp_ns) / 1e9
            travelled = math.hypot(state.x_m - old.x_m, state.y_m - old.y_m)
            self.speed_mps = travelled / dt_s
        self.newest_state = state

    def show(self, setpoint: Setpoint | None, now_s: float) -> None:
        if not self.in_place and now_s - self.printed_s < 1.0:
            return
        self.printed_s, s = now_s, self.newest_state
        sent = (
            f"sending {setpoint.forward_mps:+.2f} m/s {setpoint.yaw_rate_radps:+.2f} rad/s "
            f"{setpoint.climb_mps:+.2f} m/s up"
            if setpoint is not None
            else "no key"
        )
        where = "no state yet"
        if s is not None:
            hold = ", dead-man hold" if s.manual_hold else ""
            where = (
                f"vehicle {s.vehicle_id} {s.mode.value}{hold} at ({s.x_m:.2f}, {s.y_m:.2f}, "
                f"{s.z_m:.2f}) m, yaw {math.degrees(s.yaw_rad):.0f} deg, {self.speed_mps:.2f} m/s"
            )
        line = f"{where}; {sent}"
        if self.in_place:
            print(f"\r{line}\x1b[K", end="", flush=True)
        else:
            print(line, flush=True)


@contextmanager
def _keys_from(stream: object) -> Iterator[queue.SimpleQueue[str]]:
    """The keys of stdin, one character at a time, on a queue (END at its end); a terminal
    is put in cbreak mode (no line buffering, no echo; Ctrl-C still interrupts) and restored
    however this ends."""
    fd = stream.fileno()  # type: ignore[attr-defined]
    keys: queue.SimpleQueue[str] = queue.SimpleQueue()

    def read() -> None:
        while True:
            try:
                chunk = os.read(fd, 64)
            except OSError:
                chunk = b""
            if not chunk:
                keys.put(END)
                return
            for key in chunk.decode(errors="replace"):
                keys.put(key)

    saved = termios.tcgetattr(fd) if os.isatty(fd) else None
    if saved is not None:
        tty.setcbreak(fd)
    try:
        threading.Thread(target=read, name="keys", daemon=True).start()
        yield keys
    finally:
        if saved is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)

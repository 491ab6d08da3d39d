"""`swarm watch`: the live map of a running swarm in the terminal.

It connects as `swarm status` does (runs/latest, --run DIR or --connect EP --fleet F; a run
that has ended says so and where its summary is, at once), asks the sim for its scenario (the
map and its boxes), reads the vehicles' states, health, planned paths and sightings of free
agents, asks central's status for the registry, the targets, the surveillance zones and the
warnings, and redraws (central/watch_frame.py) at --rate-hz. `--once` draws one frame to
stdout, as soon as every vehicle of the scenario has sent a state, and exits.

Exit codes: 0 drawn (or the run ended while watched: the last line says where its summary
is); 1 the sim or central did not answer, or the run had ended; 2 bad input; 3 no router.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh
from rich.console import Console
from rich.live import Live

from central.status import (
    LATEST_RUN,
    OPERATOR_CONNECT_TIMEOUT_S,
    resolve_connection,
    run_ended,
)
from central.watch_frame import frame, lines_besides_map
from central.watch_state import WatchState, has_every_state
from messages.argtypes import number, positive_float
from messages.central import CentralStatus
from messages.keys import Keys
from messages.scenario import Scenario, load_scenario_text
from messages.sightings import Sightings
from messages.transport import Shell, add_connection_args, query_one, run_client
from messages.vehicle import Health, PathPlan, VehicleState

SCENARIO_RETRY_S = 0.2  # a query no queryable matches yet ends at once: ask again this often
CENTRAL_SILENT_FRAMES = 3  # frames without central's answer before the frame says so
MIN_COLS, MIN_ROWS = 12, 4  # a map smaller than this says nothing
UNBOUNDED_ROWS = 1000  # --height's largest: the width alone then sets the map's size


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm watch",
        description="Draw the map of a running swarm in the terminal and keep it up to date: "
        "boxes, vehicles (an arrow for the heading, coloured by health), targets by status, "
        "planned paths, surveillance zones, and a table of the vehicles. Without --connect, "
        "it watches the newest `swarm up` run (runs/latest).",
    )
    parser.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
    parser.add_argument(
        "--once", action="store_true", help="draw one frame to stdout and exit (for scripts)"
    )
    parser.add_argument(
        "--rate-hz", type=number(float, 0.1, 30.0), default=4.0, metavar="HZ",
        help="redraws per second (0.1 to 30; default 4)",
    )  # fmt: skip
    parser.add_argument(
        "--width", type=number(int, MIN_COLS, 1000), metavar="COLS",
        help=f"characters per line ({MIN_COLS} to 1000; default: the terminal's)",
    )  # fmt: skip
    parser.add_argument(
        "--height", type=number(int, MIN_ROWS, 1000), metavar="ROWS",
        help=f"lines of the map ({MIN_ROWS} to 1000; default: what the terminal leaves)",
    )  # fmt: skip
    parser.add_argument("--no-color", action="store_true", help="plain characters, no colour")
    parser.add_argument(
        "--timeout-s", type=positive_float, default=10.0,
        help="how long to wait for the sim's and central's answers (s, > 0; default 10)",
    )  # fmt: skip
    add_connection_args(parser, OPERATOR_CONNECT_TIMEOUT_S)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    run = args.run or (LATEST_RUN if args.connect is None and LATEST_RUN.exists() else None)
    resolve_connection(args)  # as swarm status: an ended run exits here, saying where it is
    return run_client("watch", args, lambda session, keys: _watch(session, keys, args, run))


def _launcher_pid(run: str | Path | None) -> int | None:
    """The pid of the run's `swarm up` (connection.json), to see it end without a summary."""
    try:
        return int(json.loads((Path(run or "") / "connection.json").read_text())["launcher_pid"])
    except (TypeError, OSError, ValueError, KeyError):  # no run folder, or no pid in it
        return None


def _watch(
    session: zenoh.Session, keys: Keys, args: argparse.Namespace, run: str | Path | None
) -> int:
    scenario = _scenario(session, keys, args.timeout_s)
    if scenario is None:
        return _fail(f"the sim did not answer on {keys.scenario} (fleet {args.fleet!r}) in "
                     f"{args.timeout_s:g} s; is the swarm running?")  # fmt: skip
    shell = Shell(session, keys, "operator", f"watch{os.getpid()}")
    try:
        shell.subscribe(keys.state_all, VehicleState)  # the one place the watch subscribes
        shell.subscribe(keys.health_all, Health)
        shell.subscribe(keys.path_all, PathPlan)
        shell.subscribe(keys.sightings_all, Sightings)
        state = WatchState(scenario)
        if args.once:
            return _once(shell, state, args)
        return _live(shell, state, args, run)
    finally:
        shell.close()


def _scenario(session: zenoh.Session, keys: Keys, timeout_s: float) -> Scenario | None:
    """The sim's scenario, asked again until timeout_s; a bad one is a ScenarioError (2)."""
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        payload = query_one(session, keys.scenario, bytes, max(0.1, left))
        if payload is not None:
            return load_scenario_text(payload.decode("utf-8"), keys.scenario)
        if left <= 0:
            return None
        time.sleep(SCENARIO_RETRY_S)


def _refresh(shell: Shell, state: WatchState, timeout_s: float) -> bool:
    """File what arrived and ask central again: whether it answered."""
    for item in shell.drain():
        state.take(item.message)
    status = query_one(shell.session, shell.keys.central_status, CentralStatus, timeout_s)
    if status is not None:
        state.status = status
    return status is not None


def _once(shell: Shell, state: WatchState, args: argparse.Namespace) -> int:
    """One frame, once central has answered and every vehicle has sent a state (or at
    --timeout-s: a silent vehicle is drawn where central last saw it, if it did)."""
    deadline = time.monotonic() + args.timeout_s
    while True:
        _refresh(shell, state, max(0.1, deadline - time.monotonic()))
        if has_every_state(state):
            break
        if time.monotonic() >= deadline:
            if state.status is None:
                return _fail(f"central did not answer on {shell.keys.central_status} "
                             f"(fleet {args.fleet!r}); is the swarm running?")  # fmt: skip
            break  # draw what there is: a silent vehicle is drawn where central saw it
        time.sleep(0.05)
    console = _console(args)
    cols, rows = _size(console, args, state)
    console.print(frame(state.snapshot(), state.info(), cols, rows))
    return 0


def _live(
    shell: Shell, state: WatchState, args: argparse.Namespace, run: str | Path | None
) -> int:
    """Redraw at --rate-hz until Ctrl-C or the end of the run."""
    console, launcher = _console(args), _launcher_pid(run)
    period_s, silent, ended = 1.0 / args.rate_hz, 0, None
    try:
        with Live(console=console, auto_refresh=False) as live:
            while ended is None:
                started = time.monotonic()
                silent = 0 if _refresh(shell, state, min(args.timeout_s, 1.0)) else silent + 1
                notes = (
                    (f"central has not answered for {silent} frames",)
                    if silent >= CENTRAL_SILENT_FRAMES
                    else ()
                )
                ended = run_ended(Path(run), launcher) if run else None
                cols, rows = _size(console, args, state)
                live.update(frame(state.snapshot(), state.info(notes), cols, rows), refresh=True)
                if ended is None:
                    time.sleep(max(0.0, period_s - (time.monotonic() - started)))
    except KeyboardInterrupt:
        return 0
    print(f"swarm watch: {ended}")  # below the last frame, which stays
    return 0


def _console(args: argparse.Namespace) -> Console:
    if args.no_color:
        return Console(color_system=None, width=args.width, highlight=False, no_color=True)
    return Console(width=args.width, highlight=False)


def _size(console: Console, args: argparse.Namespace, state: WatchState) -> tuple[int, int]:
    """(characters per line, map lines): the options'; else the terminal's width, and the
    lines it has left (not a terminal: as many as the width gives the map)."""
    cols = args.width or console.width
    if args.height:
        return cols, args.height
    if not console.is_terminal:
        return cols, UNBOUNDED_ROWS
    return cols, max(MIN_ROWS, console.height - lines_besides_map(len(state.vehicle_ids())))


def _fail(text: str) -> int:
    print(f"swarm watch: {text}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())

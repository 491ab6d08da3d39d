"""`swarm up --record` and `--foxglove`: the recorder child (`swarm record`, central/record.py)
beside the run, started after the router and before the sim so that it holds every message."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import zenoh

from messages.argtypes import number

RECORDER_READY_S = 20.0  # the recorder imports foxglove and declares its subscribers
FOXGLOVE_PORT = 8765  # Foxglove's default for a WebSocket connection
RECORD_FILE = "run.mcap"
port_number = number(int, 1, 65535)


def add_record_args(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("records and live view")
    group.add_argument(
        "--record",
        nargs="?",
        const=RECORD_FILE,
        metavar="FILE.mcap",
        help=f"record every topic into an MCAP file (default {RECORD_FILE} in the run folder; "
        "read it with `swarm replay`, `swarm plot` or Foxglove)",
    )
    group.add_argument(
        "--foxglove",
        nargs="?",
        const=FOXGLOVE_PORT,
        type=port_number,
        metavar="PORT",
        help=f"serve the run live to Foxglove on ws://127.0.0.1:PORT (default {FOXGLOVE_PORT})",
    )


def wanted(args: argparse.Namespace) -> bool:
    return args.record is not None or args.foxglove is not None


def recorder_args(args: argparse.Namespace, run_dir: Path) -> list[str]:
    """`swarm record`'s options for this run (the connection flags are the launcher's)."""
    out: list[str] = []
    if args.record is not None:
        path = Path(args.record)
        out += ["--out", str(path if path.is_absolute() else run_dir / path)]
    if args.foxglove is not None:
        out += ["--foxglove-port", str(args.foxglove)]
    return out


def recorder_lines(args: argparse.Namespace, run_dir: Path) -> list[str]:
    """What `swarm up` tells the user of its recorder."""
    lines = []
    if args.record is not None:
        path = Path(args.record)
        lines.append(f"recording into {path if path.is_absolute() else run_dir / path}")
    if args.foxglove is not None:
        lines.append(f"Foxglove: open a connection to ws://127.0.0.1:{args.foxglove}")
    return lines


def wait_for_token(session: zenoh.Session, key: str, timeout_s: float) -> bool:
    """True once the liveliness token `key` is declared (within timeout_s)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        replies = session.liveliness().get(key, timeout=0.5)
        if any(reply.ok is not None for reply in replies):
            return True
        time.sleep(0.1)
    return False

"""The embedded Zenoh router: `swarm router` (a Python Zenoh session in router mode).

In the field the `zenohd` router (deploy/zenohd.json5) does the same job; nothing else in
zenswarm depends on which one runs.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence

import zenoh

from messages.argtypes import endpoint, fleet
from messages.keys import Keys
from messages.transport import (
    DEFAULT_ENDPOINT,
    DEFAULT_FLEET,
    install_stop_signals,
    router_config,
    wait_for_stop,
    zenoh_reason,
)
from messages.transport import setup_logging as _setup_logging

_LOG = logging.getLogger("zenswarm.router")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm router",
        description="Run a Zenoh router for the swarm (every other process is its client).",
    )
    parser.add_argument(
        "--listen",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help=f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.json5",
        help="a Zenoh configuration file; --listen overrides its endpoints",
    )
    parser.add_argument(
        "--fleet",
        type=fleet,
        default=DEFAULT_FLEET,
        help="fleet whose presence key the router announces (default 'default')",
    )
    parser.add_argument("--log-level", default="INFO")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _setup_logging(args.log_level)
    listen = args.listen or [DEFAULT_ENDPOINT]
    try:
        session = zenoh.open(router_config(listen, args.config))
    except zenoh.ZError as err:
        reason = zenoh_reason(err)
        print(f"swarm router: cannot listen on {', '.join(listen)}: {reason}", file=sys.stderr)
        return 3
    stop = threading.Event()
    install_stop_signals(stop)
    with session:
        token = session.liveliness().declare_token(Keys(args.fleet).alive("router", 0))
        _LOG.info("router listening on %s", ", ".join(listen))
        wait_for_stop(stop)
        token.undeclare()
    _LOG.info("router stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())

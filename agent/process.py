"""The agent process, one per vehicle: `swarm agent --id N` / `python -m agent --id N`."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from agent.config import agent_config
from agent.links.sim_link import SimLink
from agent.node import AgentNode
from messages.central import BidRequest
from messages.command import Command
from messages.keys import Keys
from messages.scenario import ScenarioError
from messages.sim import Actuation, CameraFrame
from messages.transport import (
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    open_client,
    setup_logging,
)

_LOG = logging.getLogger("zenswarm.agent")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm agent",
        description="Run the onboard agent of one vehicle: estimation, planning, guidance, "
        "control, bidding.",
    )
    parser.add_argument("--id", type=int, required=True, dest="vehicle_id", help="vehicle id")
    parser.add_argument(
        "--scenario",
        help="scenario TOML file (default: ask the simulator for it over Zenoh)",
    )
    parser.add_argument("--log-level", default="INFO")
    add_connection_args(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level)
    keys = Keys(args.fleet)
    try:
        session = open_client(args)
    except ConnectionError as err:
        print(f"swarm agent: {err}", file=sys.stderr)
        return 3
    with session:
        try:
            scenario, text, source = obtain_scenario(
                session, keys, args.scenario, args.connect_timeout_s
            )
            config = agent_config(scenario, text, source)
            node = AgentNode(args.vehicle_id, scenario, config, keys)
        except ScenarioError as err:
            print(f"swarm agent: {err}", file=sys.stderr)
            return 2
        shell = Shell(session, keys, "agent", args.vehicle_id)
        install_stop_signals(shell.stop)
        link = SimLink(shell, args.vehicle_id)
        link.start(lambda _reading: None)
        shell.subscribe(keys.camera, CameraFrame)
        shell.subscribe(keys.command(args.vehicle_id), Command)
        shell.subscribe(keys.bid_request, BidRequest)
        shell.announce()
        _LOG.info("agent %d up in fleet %s", args.vehicle_id, args.fleet)
        try:
            while not shell.stop.is_set():
                items = shell.drain(first_timeout_s=0.2)
                if not items:
                    continue
                for key, message in node.step([item.message for item in items]):
                    if isinstance(message, Actuation):
                        link.write(message)
                    else:
                        shell.publish(key, message)
        finally:
            link.close()
            shell.close()
    _LOG.info("agent %d stopped", args.vehicle_id)
    return 0


if __name__ == "__main__":
    sys.exit(main())

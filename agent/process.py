"""The agent process, one per vehicle: `swarm agent --id N` / `python -m agent --id N`."""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import time
from collections.abc import Sequence

import zenoh

from agent.config import agent_config
from agent.factory import make_agent
from agent.links.sim_link import SimLink
from messages.central import BidRequest
from messages.command import Command
from messages.keys import Keys
from messages.sim import Actuation, CameraFrame, Sensors
from messages.transport import (
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    run_client,
)
from messages.validate import check_scenario
from messages.vehicle import Intent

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
    add_connection_args(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_client("agent", args, lambda session, keys: _serve(session, keys, args))


def _serve(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    scenario, text, source = obtain_scenario(session, keys, args.scenario, args.connect_timeout_s)
    config = agent_config(scenario, text, source)
    check_scenario(scenario, text, source, config.inflation_margin_m)  # impossible: exit 2
    node = make_agent(args.vehicle_id, scenario, config, keys)
    shell = Shell(session, keys, "agent", args.vehicle_id)
    install_stop_signals(shell.stop)
    link = SimLink(shell, args.vehicle_id)
    link.start(lambda _reading: None)
    shell.subscribe(keys.camera, CameraFrame)
    shell.subscribe(keys.command(args.vehicle_id), Command)
    shell.subscribe(keys.bid_request, BidRequest)
    shell.subscribe(keys.intent_all, Intent)  # every neighbour, for collision avoidance
    central_changes: queue.SimpleQueue[bool] = queue.SimpleQueue()
    shell.watch_alive(keys.alive_all("central"), lambda _key, up: central_changes.put(up))
    node.warm_up()  # compile or load the planners before the sim counts on this agent
    shell.announce()
    _LOG.info("agent %d up in fleet %s", args.vehicle_id, args.fleet)
    last_sensors, link_stopped = time.monotonic(), False
    try:
        while not shell.stop.is_set():
            items = shell.drain(first_timeout_s=0.2)
            while not central_changes.empty():
                node.set_central_alive(central_changes.get())
            if any(isinstance(item.message, Sensors) for item in items):
                last_sensors, link_stopped = time.monotonic(), False
            elif not link_stopped and time.monotonic() - last_sensors > node.config.link_timeout_s:
                _LOG.warning(
                    "no sensors for %.1f s: stopping the motors", node.config.link_timeout_s
                )
                link.write(node.stop_actuation())  # failsafe: vehicle link silent
                link_stopped = True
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

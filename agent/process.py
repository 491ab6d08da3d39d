"""The agent process, one per vehicle: `swarm agent --id N` / `python -m agent --id N`."""

from __future__ import annotations

import argparse
import logging
import os
import queue
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import msgspec
import zenoh

from agent.check import CheckSettings, report, run_checks
from agent.deploy_config import (
    SIM_URL,
    DeployConfig,
    DeployConfigError,
    link_kind,
    load_deploy_config,
    signing_config,
)
from agent.health.link_watch import LinkWatch
from agent.links.sim_link import SimLink
from messages.central import BidRequest
from messages.command import Command
from messages.fence import Geofence
from messages.keys import Keys
from messages.lazy_imports import defer_filterpy_stats
from messages.operator import ManualControl
from messages.sim import Actuation, CameraFrame, Sensors
from messages.transport import (
    DEFAULT_ENDPOINT,
    DEFAULT_FLEET,
    Inbound,
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    run_client,
    settle_heap,
)
from messages.validate import check_scenario
from messages.vehicle import Bid, Health, Intent, VehicleState

if TYPE_CHECKING:  # imported at run time only where used: by the vehicle's kind and link
    from agent.autopilot_serve import AutopilotNode
    from agent.node import AgentNode
    from agent.quad_node import QuadAgentNode

_LOG = logging.getLogger("zenswarm.agent")
CENTRAL_SENDER = "central/0"
# How long (wall s) a step waits for central's messages named by its Sensors: they travel on
# loopback in well under a millisecond, so only a lost one waits this long.
WAIT_FOR_CENTRAL_S = 0.5
# A loop that did not run for this long (wall s; it turns every 0.05 s) was frozen or starved:
# its task may have gone to others meanwhile, so it holds until central confirms it.
RESYNC_GAP_S = 2.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm agent",
        description="Run the onboard agent of one vehicle: estimation, planning, guidance, "
        "control, bidding.",
        conflict_handler="resolve",  # --config below takes the agent's TOML too
    )
    parser.add_argument(
        "--id", type=int, dest="vehicle_id", help="vehicle id (required unless --config gives it)"
    )
    parser.add_argument(
        "--scenario",
        help="scenario TOML file (default: ask the simulator for it over Zenoh)",
    )
    add_connection_args(parser)
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="FILE.toml: the agent's site configuration (id, fleet, vehicle link, router "
        "endpoints, keys: deploy/README.md), flags override it; FILE.json5: a Zenoh "
        "configuration (TLS, access control...)",
    )
    parser.add_argument(
        "--link",
        dest="link_flag",
        metavar="URL",
        help="the vehicle link: sim:// (default: the simulator over Zenoh) or a MAVLink URL to "
        "the flight controller (udpin://0.0.0.0:14540, serial:///dev/ttyACM0:921600, "
        "tcp://HOST:PORT); overrides the config's link.url",
    )
    parser.add_argument(
        "--tick-load-ms",
        type=float,
        default=0.0,
        metavar="MS",
        help="testing: spin this long (wall ms) in every tick before actuating, as a slower "
        "computer would (default 0)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="check the config, numba cache, vehicle link, its heartbeat and the router, one "
        "line each, then exit (0 only if all pass)",
    )
    parser.set_defaults(fleet=None, connect_timeout_s=None)  # None: from the file, else default
    return parser


@dataclass
class StepGate:
    """When the agent steps, so that a step's inbox does not depend on thread timing.

    Everything that arrives waits for the next Sensors; in lockstep those Sensors name central's
    newest command to this vehicle and BidRequest (central_seqs) and the neighbours' newest
    Intents (intent_seqs), and the step waits until they are here too (zenoh-python hands
    each subscriber's samples over on a thread of its own, so the sim's Sensors can overtake
    central's command though central sent it first), at most WAIT_FOR_CENTRAL_S of wall time.
    With the link stopped (failsafe) nothing waits. It also keeps the header.seq of the newest
    reports and Intent published, for the actuation (report_seqs, intent_seq)."""

    held: list[Inbound] = field(default_factory=list)
    command_seq: int = -1  # newest seen from central
    bid_request_seq: int = -1
    camera_seq: int = -1  # newest CameraFrame seen (the sim names the one due in its Sensors)
    waiting_since: float | None = None
    published: dict[type, int] = field(default_factory=dict)
    intent_seqs: dict[int, int] = field(default_factory=dict)  # newest heard, by neighbour

    def offer(self, items: list[Inbound], now_wall_s: float, link_stopped: bool) -> list[Inbound]:
        """The inbox of a step to run now, as it arrived (empty: not yet)."""
        for item in items:
            message = item.message
            sent_by_central = getattr(message.header, "sender", "") == CENTRAL_SENDER
            if isinstance(message, BidRequest) and sent_by_central:
                self.bid_request_seq = max(self.bid_request_seq, message.header.seq)
            elif isinstance(message, Command) and sent_by_central:
                self.command_seq = max(self.command_seq, message.header.seq)
            elif isinstance(message, CameraFrame):
                self.camera_seq = max(self.camera_seq, message.header.seq)
            elif isinstance(message, Intent):
                heard = self.intent_seqs.get(message.vehicle_id, -1)
                self.intent_seqs[message.vehicle_id] = max(heard, message.header.seq)
            self.held.append(item)
        reading = next((i.message for i in self.held if isinstance(i.message, Sensors)), None)
        if not link_stopped:
            if reading is None:
                return []
            command_seq, bid_request_seq = reading.central_seqs
            here = (
                self.command_seq >= command_seq
                and self.bid_request_seq >= bid_request_seq
                and self.camera_seq >= reading.camera_seq
            )
            neighbours = all(
                self.intent_seqs.get(v, -1) >= seq for v, seq in reading.intent_seqs.items()
            )
            if not (here and neighbours):
                if self.waiting_since is None:
                    self.waiting_since = now_wall_s
                if now_wall_s - self.waiting_since < WAIT_FOR_CENTRAL_S:
                    return []
                what = "central's messages" if not here else "the neighbours' Intents"
                _LOG.warning("tick %d: %s did not come", reading.tick, what)
                self._give_up(reading)
        inbox, self.held, self.waiting_since = self.held, [], None
        return inbox

    def _give_up(self, reading: Sensors) -> None:
        """What these Sensors named and never came is not waited for again: samples queued
        for a process that was stopped (SIGSTOP, a stall) are dropped, and every later tick
        would wait WAIT_FOR_CENTRAL_S for them (a 12 s freeze made a run crawl)."""
        command_seq, bid_request_seq = reading.central_seqs
        self.command_seq = max(self.command_seq, command_seq)
        self.bid_request_seq = max(self.bid_request_seq, bid_request_seq)
        self.camera_seq = max(self.camera_seq, reading.camera_seq)
        for vehicle_id, seq in reading.intent_seqs.items():
            self.intent_seqs[vehicle_id] = max(self.intent_seqs.get(vehicle_id, -1), seq)

    def note_published(self, message: Any) -> None:
        if isinstance(message, VehicleState | Bid | Health | Intent):
            self.published[type(message)] = message.header.seq

    def report_seqs(self) -> tuple[int, int, int]:
        get = self.published.get
        return (get(VehicleState, -1), get(Bid, -1), get(Health, -1))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    site: DeployConfig | None = None
    site_path = args.config if args.config and args.config.endswith(".toml") else None
    if site_path:
        args.config = None
        try:
            site = load_deploy_config(site_path)
        except DeployConfigError as err:
            if not args.check:
                print(f"swarm agent: {err}", file=sys.stderr)
                return 2
    _merge(args, site)
    if args.check:
        return report(run_checks(_check_settings(args, site_path, site)))
    if args.vehicle_id is None:
        parser.error("--id is required (or --config FILE.toml with [agent] id)")
    if not args.link_url:
        print(f"swarm agent: {site_path}: link.url: not configured", file=sys.stderr)
        return 2
    try:
        args.link_kind = link_kind(args.link_url)
    except ValueError as err:
        print(f"swarm agent: --link: {err}", file=sys.stderr)
        return 2
    args.signing = signing_config(site.link) if site else None
    return run_client("agent", args, lambda session, keys: _serve(session, keys, args))


def _merge(args: argparse.Namespace, site: DeployConfig | None) -> None:
    """Fill what the flags left unset from the site configuration, else the defaults."""
    if site is not None:
        if args.vehicle_id is None:
            args.vehicle_id = site.agent.id
        args.scenario = args.scenario or site.agent.scenario or None
        args.connect = args.connect or site.zenoh.connect
        args.config = args.config or site.zenoh.config or None
        if site.agent.numba_cache_dir:
            # numba reads it at import: the node (and numba) are imported after this
            os.environ.setdefault("NUMBA_CACHE_DIR", site.agent.numba_cache_dir)
    args.fleet = (
        args.fleet
        or (site.agent.fleet if site else None)
        or os.environ.get("ZENSWARM_FLEET", DEFAULT_FLEET)
    )
    timeout_s = site.zenoh.connect_timeout_s if site else 10.0
    args.connect_timeout_s = args.connect_timeout_s or timeout_s
    args.link_url = args.link_flag or (site.link.url if site else SIM_URL)
    args.heartbeat_timeout_s = site.link.heartbeat_timeout_s if site else 3.0


def _check_settings(
    args: argparse.Namespace, site_path: str | None, site: DeployConfig | None
) -> CheckSettings:
    return CheckSettings(
        config_path=site_path,
        link_url=args.link_url,
        endpoints=args.connect or [DEFAULT_ENDPOINT],
        zenoh_config=args.config,
        fleet=args.fleet,
        cache_dir=os.environ.get("NUMBA_CACHE_DIR"),
        heartbeat_timeout_s=args.heartbeat_timeout_s,
        scenario=args.scenario,
        signing=signing_config(site.link) if site else None,
    )


def _serve(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    defer_filterpy_stats()  # scipy.stats only if a filter's likelihood is ever read
    from agent.config import agent_config  # after NUMBA_CACHE_DIR is set (_merge)
    from agent.factory import make_agent

    on_autopilot = args.link_kind == "mavlink"
    if on_autopilot:  # pymavlink and the autopilot stage, only on an autopilot link
        from agent.autopilot_serve import (
            NotAQuadrotor,
            make_autopilot_agent,
            open_driver,
            run_autopilot_loop,
        )

    scenario, text, source = obtain_scenario(session, keys, args.scenario, args.connect_timeout_s)
    config = agent_config(scenario, text, source)
    check_scenario(scenario, text, source, config.inflation_margin_m)  # impossible: exit 2
    autopilot: AutopilotNode | None = None
    sim_node: AgentNode | QuadAgentNode | None = None
    if on_autopilot:  # the flight controller flies: the autopilot stage
        try:
            autopilot = make_autopilot_agent(
                args.vehicle_id, scenario, config, keys, args.heartbeat_timeout_s
            )
        except NotAQuadrotor as err:
            print(f"swarm agent: --link {args.link_url}: {err}", file=sys.stderr)
            return 2
    else:
        sim_node = make_agent(args.vehicle_id, scenario, config, keys)
    node = autopilot or sim_node
    assert node is not None
    shell = Shell(session, keys, "agent", args.vehicle_id)
    if hasattr(node, "inbound"):  # its refusals count with the transport's, in Diagnostics
        node.inbound.rejections = shell.rejections
    install_stop_signals(shell.stop)
    link = SimLink(shell, args.vehicle_id)
    if not on_autopilot:
        link.start(lambda _reading: None)
    shell.subscribe(keys.camera, CameraFrame)
    shell.subscribe(keys.command(args.vehicle_id), Command)
    shell.subscribe(keys.bid_request, BidRequest)
    shell.subscribe(keys.geofence, Geofence)  # central's run-time fence (swarm fence)
    shell.subscribe(keys.intent_all, Intent)  # every neighbour, for collision avoidance
    shell.subscribe(keys.manual(args.vehicle_id), ManualControl)  # `swarm drive`
    central_changes: queue.SimpleQueue[bool] = queue.SimpleQueue()
    shell.watch_alive(keys.alive_all("central"), lambda _key, up: central_changes.put(up))
    node.warm_up()  # compile or load the planners before the sim counts on this agent
    shell.announce()
    _LOG.info("agent %d up in fleet %s, link %s", args.vehicle_id, args.fleet, args.link_url)
    if autopilot is not None:
        driver = open_driver(args.link_url, args.vehicle_id, args.signing)
        run_autopilot_loop(shell, autopilot, driver, central_changes)
        shell.close()
        return 0
    assert sim_node is not None
    node = sim_node
    link_watch, link_stopped = LinkWatch(node.config.link_timeout_s, time.monotonic()), False
    gate = StepGate()
    settle_heap()
    last_loop = time.monotonic()
    try:
        while not shell.stop.is_set():
            items = shell.drain(first_timeout_s=0.05)
            if time.monotonic() - last_loop > RESYNC_GAP_S:
                _LOG.warning(
                    "not running for %.1f s: holding until central confirms the task",
                    time.monotonic() - last_loop,
                )
                node.resync()
            last_loop = time.monotonic()
            while not central_changes.empty():
                node.set_central_alive(central_changes.get())
            sensed = [item.message for item in items if isinstance(item.message, Sensors)]
            if sensed:
                shell.set_lockstep(sensed[-1].lockstep)
                link_watch.heard(time.monotonic())
                link_stopped = False
            elif not link_stopped and link_watch.silent(time.monotonic()):
                _LOG.warning("no sensors for %.1f s: stopping the motors", link_watch.timeout_s())
                link.write(node.stop_actuation())  # failsafe: vehicle link silent
                link_stopped = True
            inbox = gate.offer(items, time.monotonic(), link_stopped)
            if not inbox:
                continue
            readings = [i for i in inbox if isinstance(i.message, Sensors)]
            node.deadlines.begin(  # was the last actuation late? were readings skipped?
                [i.arrived_s for i in readings], [i.message.applied_tick for i in readings]
            )
            for key, message in node.step([item.message for item in inbox]):
                if isinstance(message, Actuation):
                    _spin(args.tick_load_ms / 1e3)
                    seqs = gate.report_seqs()
                    intent_seq = gate.published.get(Intent, -1)
                    link.write(
                        msgspec.structs.replace(message, report_seqs=seqs, intent_seq=intent_seq)
                    )
                    node.deadlines.sent(time.monotonic(), message.tick)
                else:
                    gate.note_published(message)
                    shell.publish(key, message)
    finally:
        link.close()
        shell.close()
    _LOG.info("agent %d stopped", args.vehicle_id)
    return 0


def _spin(duration_s: float) -> None:
    """Busy-wait (a CPU load, not a sleep) for duration_s of wall time."""
    until = time.monotonic() + duration_s
    while time.monotonic() < until:
        pass


if __name__ == "__main__":
    sys.exit(main())

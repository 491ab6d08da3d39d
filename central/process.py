"""The central process: `swarm central` / `python -m central`."""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from agent.config import agent_config
from agent.planning.fence import fenced_grid
from agent.planning.grid import scenario_grid
from central.allocate import warm_up_allocators
from central.assignment.slots import slot_spacing_m
from central.config import central_config
from central.costs import PlannerCosts
from central.follow_policy import follow_policy
from central.inbound import CentralInbound
from central.journal import JOURNAL_NAME, Journal
from central.liveliness import PresenceDebounce
from central.node import CentralNode
from central.pacer import Pacer
from central.patrols import surveillance_policy
from central.watchdog import SilenceWatch
from messages.central import AddTarget, CentralStatus, SetMode
from messages.fence import SetGeofence
from messages.keys import Keys, id_from_key
from messages.operator import RemoveTarget, VehicleOrder
from messages.scenario import Scenario, largest_body_radius_m
from messages.sightings import Sightings
from messages.sim import CameraFrame, Clock, TickAnswer, TickBarrier
from messages.transport import (
    Inbound,
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    run_client,
    settle_heap,
)
from messages.validate import check_scenario
from messages.vehicle import Bid, Health, VehicleState

_LOG = logging.getLogger("zenswarm.central")
TICK_S = 0.05  # how often deadlines and retries are checked when nothing arrives


def vehicle_ranges_m(scenario: Scenario, cruise_speed_mps: float) -> dict[int, float]:
    """Each vehicle's range (m) for central's routes: its `max_route_m`, and for a quadrotor
    at most what its battery gives at the cruise speed (issue 14)."""
    battery_m = scenario.quadrotor.battery_range_m(cruise_speed_mps)
    ranges = {
        v.id: min(v.max_route_m, battery_m) if v.kind == "quadrotor" else v.max_route_m
        for v in scenario.vehicles
    }
    return {v: r for v, r in ranges.items() if math.isfinite(r)}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm central",
        description="Run central: the fleet registry, target allocation and the status service.",
    )
    parser.add_argument("--scenario", help="scenario TOML file (default: ask the simulator)")
    parser.add_argument(
        "--state-dir",
        type=Path,
        help=f"keep central's journal ({JOURNAL_NAME}, SQLite) here; a central started again "
        "with the same folder takes up the mission where it stopped (default: no journal)",
    )
    add_connection_args(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_client("central", args, lambda session, keys: _serve(session, keys, args))


def open_journal(node: CentralNode, state_dir: Path | None) -> Journal | None:
    """The journal in state_dir (None: none); a journaled mission is taken up by the node."""
    if state_dir is None:
        return None
    journal = Journal(state_dir / JOURNAL_NAME)
    snapshot = journal.load()
    if snapshot is not None:
        node.restore(snapshot, node.config.restart_settle_s)
        node.warn(f"restarted from the journal {journal.path}")
    return journal


def _serve(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    scenario, text, source = obtain_scenario(session, keys, args.scenario, args.connect_timeout_s)
    margin_m = agent_config(scenario, text, source).inflation_margin_m
    check_scenario(scenario, text, source, margin_m)  # an impossible one: exit 2, why said
    inflation_m = scenario.vehicle.body_radius_m + margin_m
    costs = PlannerCosts(
        fenced_grid(scenario_grid(scenario.map, inflation_m), scenario.geofence, inflation_m)
    )
    config = central_config(scenario, text, source)
    node = CentralNode(
        config,
        keys,
        scenario.targets,
        {v.id: v.priority for v in scenario.vehicles},
        costs.between,
        ranges_m=vehicle_ranges_m(scenario, agent_config(scenario).flight.max_speed_mps),
        slot_spacing_m=slot_spacing_m(largest_body_radius_m(scenario)),
        is_free=costs.is_free,
        approach=costs.approach_point,
        follow=follow_policy(scenario, central_config(scenario).reaction, costs.grid),
        surveillance=surveillance_policy(config, costs),
        map_size_m=(scenario.map.width_m, scenario.map.height_m),
    )
    journal = open_journal(node, args.state_dir)
    lock = threading.Lock()  # the status queryable reads the node from Zenoh's thread
    shell = Shell(session, keys, "central", 0)
    fleet_ids, target_ids = (v.id for v in scenario.vehicles), (t.id for t in scenario.targets)
    inbound = CentralInbound(scenario.map, fleet_ids, target_ids, shell.rejections)
    install_stop_signals(shell.stop)
    alive_changes: list[tuple[int, bool]] = []
    presence = PresenceDebounce()  # a router restart is not the loss of every vehicle
    silence = SilenceWatch()  # on the wall clock: a dead sim freezes central's own
    timing: dict[int, Health] = {}  # each vehicle's newest Health: how it meets its ticks

    def on_alive(key: str, alive: bool) -> None:
        vehicle = id_from_key(key, -1)
        if vehicle.isdigit():
            with lock:
                alive_changes.append((int(vehicle), alive))

    def status() -> object:
        with lock:
            return _with_watch(node.status(), silence, timing, time.monotonic())

    shell.subscribe(keys.camera, CameraFrame)
    shell.subscribe(keys.clock, Clock)
    shell.subscribe(keys.state_all, VehicleState)
    shell.subscribe(keys.bid_all, Bid)
    shell.subscribe(keys.health_all, Health)
    shell.subscribe(keys.sightings_all, Sightings)  # counted for now (issue 12: tracking)
    shell.subscribe(keys.central_command, SetMode)
    shell.subscribe(keys.central_targets, AddTarget)
    shell.subscribe(keys.central_remove_target, RemoveTarget)
    shell.subscribe(keys.central_orders, VehicleOrder)
    shell.subscribe(keys.central_fence, SetGeofence)  # swarm fence
    shell.watch_alive(keys.alive_all("agent"), on_alive)
    shell.serve(keys.central_status, status)
    shell.subscribe(keys.tick_barrier, TickBarrier)
    warm_up_allocators()  # compile or load them before the first round needs them
    shell.announce()
    _LOG.info("central up in fleet %s", args.fleet)
    pacer = Pacer()

    def handle(now_s: float, messages: list[Any]) -> list[tuple[str, Any]]:
        with lock:
            host_now_s = time.monotonic()
            changes = [
                change
                for vehicle_id, alive in sorted(alive_changes)
                for change in presence.change(vehicle_id, alive, host_now_s)
            ]
            alive_changes.clear()
            for vehicle_id, alive in changes + presence.due(host_now_s):
                node.on_alive(vehicle_id, alive)
                if not alive:
                    silence.forget(vehicle_id)
            out = [pair for message in messages for pair in node.handle(now_s, message)]
            out += node.tick(now_s)
            if journal is not None:
                journal.save(node.snapshot())  # before anything is published: write-ahead
            return out

    settle_heap()
    try:
        while not shell.stop.is_set():
            out: list[tuple[str, Any]] = []
            host_now_s = time.monotonic()
            batches = pacer.poll(host_now_s)
            items = shell.drain(first_timeout_s=TICK_S)
            now = time.monotonic()
            with lock:  # on the wall clock: a dead sim freezes central's own
                _watch(silence, timing, items, now)
                for warning in silence.check(now):
                    node.warn(warning)
            for item in items:
                # stamps judged against the camera clock as it arrives (the node's moves only
                # when the pacer hands a tick over)
                if inbound.admit(now, item.key, item.message, inbound.clock.clock_ns):
                    batches += pacer.offer(item.message, now)
            for now_s, messages, barrier in batches:
                out = handle(now_s, messages)
                for _key, message in out:
                    pacer.note_sent(message)
                if barrier is not None:
                    key = keys.central_tick
                    header = node.stamper.header(key, barrier.sim_time_ns)
                    answer = TickAnswer(
                        header=header,
                        tick=barrier.tick,
                        command_seqs=dict(pacer.command_seqs),
                        bid_request_seq=pacer.bid_request_seq,
                    )
                    out.append((key, answer))
                for key, message in out:
                    shell.publish(key, message)
            if not pacer.lockstep:
                for key, message in handle(time.monotonic(), []):
                    shell.publish(key, message)
    finally:
        shell.close()
        if journal is not None:
            journal.close()
    _LOG.info("central stopped")
    return 0


def _watch(
    silence: SilenceWatch, timing: dict[int, Health], items: list[Inbound], now_s: float
) -> None:
    """Feed the silence watch (clock ticks, state stamps) and keep the newest Health."""
    for item in items:
        message = item.message
        if isinstance(message, Clock):
            silence.on_clock(now_s, message.sim_time_ns)
        elif isinstance(message, VehicleState):
            silence.on_state(message.vehicle_id, message.header.stamp_ns, now_s)
        elif isinstance(message, Health):
            timing[message.vehicle_id] = message


def _with_watch(
    status: CentralStatus, silence: SilenceWatch, timing: dict[int, Health], now_s: float
) -> CentralStatus:
    """Central's status with the silences and each vehicle's deadlines (from its Health)."""
    vehicles = []
    for entry in status.vehicles:
        health = timing.get(entry.vehicle_id)
        vehicles.append(
            msgspec.structs.replace(
                entry,
                link_silent_s=silence.link_silent_s(entry.vehicle_id, now_s),
                **(
                    {}
                    if health is None
                    else {
                        "ticks": health.ticks,
                        "late_ticks": health.late_ticks,
                        "latency_p50_ms": health.latency_p50_ms,
                        "latency_p99_ms": health.latency_p99_ms,
                    }
                ),
            )
        )
    return msgspec.structs.replace(
        status, vehicles=tuple(vehicles), sim_silent_s=silence.sim_silent_s(now_s)
    )


if __name__ == "__main__":
    sys.exit(main())

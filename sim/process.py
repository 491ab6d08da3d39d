"""The simulator process: `swarm sim` / `python -m sim`.

Lockstep: tick k+1 starts when every live agent has sent its Actuation for tick k, or after
lockstep_timeout_s (the tick is counted late). Real time: ticks at wall-clock pace.
--mavlink: every vehicle is flown by its own PX4-compatible autopilot over MAVLink/UDP, in
real time (sim/mavlink_mode.py says why and how); --sitl adds: start at once without waiting
for agents or central, and run until stopped (`swarm sitl`).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np
import zenoh

from agent.config import agent_config
from messages.argtypes import seed
from messages.fence import Geofence
from messages.keys import Keys, id_from_key
from messages.scenario import ScenarioError, load_scenario
from messages.sim import (
    Actuation,
    CameraFrame,
    FaultRefusal,
    InjectFault,
    Sensors,
    TickAnswer,
    TickBarrier,
)
from messages.transport import (
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    run_client,
    settle_heap,
    wait_for_stop,
)
from messages.validate import check_scenario
from sim.config import sim_config
from sim.mavlink_mode import add_mavlink_args, log_events, ports_of, run_mavlink
from sim.node import SimNode
from sim.timing import TickTiming
from sim.verdict import Referee, VerdictFile

_LOG = logging.getLogger("zenswarm.sim")
PEERS_SAID_EVERY_S = 10.0  # who is still missing at startup, this often (wall s)


class AlivePeers:
    """The set of live agent ids and whether central is up, from liveliness tokens."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.agents: set[int] = set()
        self.central = False

    def on_change(self, key: str, alive: bool) -> None:
        role, process_id = id_from_key(key, -2), id_from_key(key, -1)
        with self._lock:
            if role == "central":
                self.central = alive
            elif role == "agent" and process_id.isdigit():
                (self.agents.add if alive else self.agents.discard)(int(process_id))
            _LOG.info("%s %s is %s", role, process_id, "up" if alive else "gone")

    def live_agents(self) -> set[int]:
        with self._lock:
            return set(self.agents)


def add_time_args(parser: argparse.ArgumentParser) -> None:
    """--lockstep / --realtime and --seed, shared by `swarm sim` and `swarm up`."""
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        default=True,
        help="the sim waits for every live agent each tick: reproducible, faster than real "
        "time (default)",
    )
    mode.add_argument(
        "--realtime", dest="lockstep", action="store_false", help="the sim steps at wall-clock pace"
    )
    parser.add_argument(
        "--seed", type=seed, help="random seed, 0 or more (default: the scenario's)"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm sim", description="Run the simulated world of a scenario."
    )
    parser.add_argument("scenario", help="scenario TOML file")
    add_time_args(parser)
    add_mavlink_args(parser)
    parser.add_argument(
        "--verdict",
        metavar="FILE.json",
        help="write the run's verdict here, judged from the sim's true state, once it is "
        "known (every target truly reached, or the time limit); `swarm up` reads it",
    )
    parser.add_argument(
        "--sitl",
        action="store_true",
        help="with --mavlink: start at once (no agents, no central) and run until stopped",
    )
    add_connection_args(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:  # a bad or impossible scenario is said before connecting to anything
        scenario, text = load_scenario(args.scenario)
        margin_m = agent_config(scenario, text, args.scenario).inflation_margin_m
        check_scenario(scenario, text, args.scenario, margin_m)
    except ScenarioError as err:
        print(f"swarm sim: {err}", file=sys.stderr)
        return 2
    if args.sitl and not args.mavlink:
        print("swarm sim: --sitl needs --mavlink", file=sys.stderr)
        return 2
    try:
        ports_of(len(scenario.vehicles), args.base_port, args.gcs_port)
    except ValueError as err:
        print(f"swarm sim: {err}", file=sys.stderr)
        return 2
    return run_client("sim", args, lambda session, keys: _serve(session, keys, args))


def _serve(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    scenario, text, source = obtain_scenario(session, keys, args.scenario, 0.0)
    config = sim_config(scenario, text, source)
    seed = scenario.seed if args.seed is None else args.seed
    rng = np.random.default_rng(seed)
    node = SimNode(scenario, config, keys, rng, lockstep=args.lockstep, free_seed=seed)
    shell = Shell(session, keys, "sim", 0)
    shell.set_lockstep(node.lockstep)
    install_stop_signals(shell.stop)
    peers = AlivePeers()
    shell.watch_alive(keys.alive_all("agent"), peers.on_change)
    shell.watch_alive(keys.alive_all("central"), peers.on_change)
    shell.subscribe(keys.actuation_all, Actuation)
    shell.subscribe(keys.faults, InjectFault)
    shell.subscribe(keys.geofence, Geofence)  # the fence in force, judged (sim/fence.py)
    shell.subscribe(keys.central_tick, TickAnswer)
    shell.serve(f"{keys.faults}/list", node.fault_list)
    scenario_bytes = text.encode("utf-8")
    shell.serve(keys.scenario, lambda: scenario_bytes)
    shell.announce()
    verdict = VerdictFile(Referee(scenario), args.verdict)
    try:
        expected = {v.id for v in scenario.vehicles}
        if not (args.mavlink and args.sitl):
            # lockstep waits for them all: a run started without some would not be the
            # scenario's (a first start compiles the allocators and can take a minute under
            # load); the launcher's wall limit and its watch on dead children bound the wait
            timeout_s = math.inf if node.lockstep and not args.mavlink else config.startup_timeout_s
            _wait_for_peers(shell, peers, expected, timeout_s)
        if args.mavlink:
            limit_s = None if args.sitl else scenario.success.time_limit_s
            run_mavlink(shell, node, args, limit_s, verdict.observe)
            if not shell.stop.is_set():
                verdict.close()
            wait_for_stop(shell.stop)
        else:
            _run(shell, node, peers, scenario.success.time_limit_s, verdict)
    finally:
        shell.close()
    return 0


def _wait_for_peers(shell: Shell, peers: AlivePeers, expected: set[int], timeout_s: float) -> None:
    started = time.monotonic()
    said = started
    while not shell.stop.is_set() and time.monotonic() - started < timeout_s:
        if expected <= peers.live_agents() and peers.central:
            _LOG.info("all %d agents and central are up: starting", len(expected))
            return
        if time.monotonic() - said >= PEERS_SAID_EVERY_S:
            said = time.monotonic()
            missing = sorted(expected - peers.live_agents())
            _LOG.info("waiting for agents %s (central up: %s)", missing, peers.central)
        time.sleep(0.02)
    missing = sorted(expected - peers.live_agents())
    _LOG.warning("starting without agents %s (central up: %s)", missing, peers.central)


def _run(
    shell: Shell,
    node: SimNode,
    peers: AlivePeers,
    time_limit_s: float,
    verdict: VerdictFile,
) -> None:
    dt_wall = node.config.dt_s / node.config.realtime_speed
    start_wall = time.monotonic()
    sync = CentralSync()
    timing = TickTiming(node.vehicle_ids)
    report_every = max(1, round(1.0 / node.config.dt_s))  # timing in the Truth once a sim s
    settle_heap()
    while not shell.stop.is_set() and node.time_s <= time_limit_s:
        node.timing = timing.report() if node.tick % report_every == 0 else ()
        outputs = node.outputs()
        for key, message in outputs:
            shell.publish(key, sync.outgoing(message))
        timing.published(node.tick, time.monotonic())
        verdict.observe(outputs)  # judged from the truth the sim publishes, not what it hears
        if node.lockstep:
            answers, late = _collect_lockstep(shell, node, peers, timing)
            node.late_ticks += late
            sync.answered(answers)
            if peers.central:
                node.late_ticks += _wait_for_central(shell, node, peers, sync, answers)
            else:
                sync.answer = None  # nothing of central's to wait for (a new one starts over)
        else:
            next_tick = start_wall + (node.tick + 1) * dt_wall
            answers = _collect_until(shell, node, next_tick, timing)
        timing.moved_on(node.tick, peers.live_agents())
        # only this tick's answers: a vehicle keeps its last duties by itself, and one whose
        # actuations stop must see them stop, or its watchdog never fires (a partition)
        node.advance(answers)
        log_events(node)
    _LOG.info(
        "sim stopped at t=%.2f s, %d ticks (%d late)", node.time_s, node.tick, node.late_ticks
    )
    if not shell.stop.is_set():
        verdict.close()
    wait_for_stop(shell.stop)


def _collect_lockstep(
    shell: Shell, node: SimNode, peers: AlivePeers, timing: TickTiming
) -> tuple[dict[int, Actuation], int]:
    """Actuations for the current tick from every live agent, or what came before the timeout."""
    deadline = time.monotonic() + node.config.lockstep_timeout_s
    answers: dict[int, Actuation] = {}
    while not shell.stop.is_set():
        live = {v for v in peers.live_agents() & node.vehicle_ids if not node.link_dropped(v)}
        if not live:  # nobody to wait for: keep wall-clock pace rather than racing ahead
            shell.stop.wait(node.config.dt_s / node.config.realtime_speed)
            return answers, 0
        waiting = live - set(answers)
        if not waiting:
            return answers, 0
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            _LOG.warning("tick %d: no answer from agents %s in time", node.tick, sorted(waiting))
            return answers, 1
        for item in shell.drain(first_timeout_s=min(remaining, 0.05)):
            message = item.message
            if isinstance(message, Actuation):
                timing.answered(message.vehicle_id, message.tick, node.tick, item.arrived_s)
                if message.tick == node.tick:
                    answers[message.vehicle_id] = message
            elif isinstance(message, InjectFault | Geofence):
                _log_injection(node, message)
    return answers, 0


@dataclass
class CentralSync:
    """Lockstep with central: what each side must hold before it handles a tick.
    camera_seq: the newest CameraFrame's header.seq published; answer: central's last."""

    camera_seq: int = -1
    answer: TickAnswer | None = None
    intent_seqs: dict[int, int] = field(default_factory=dict)  # the agents' newest Intents

    def outgoing(self, message: Any) -> Any:
        """A sim output as published: Sensors carry central's newest seqs for the vehicle."""
        if isinstance(message, CameraFrame):
            self.camera_seq = message.header.seq
        elif isinstance(message, Sensors):
            seqs = (-1, -1)
            if self.answer is not None:
                command_seq = self.answer.command_seqs.get(message.vehicle_id, -1)
                seqs = (command_seq, self.answer.bid_request_seq)
            return msgspec.structs.replace(
                message,
                central_seqs=seqs,
                camera_seq=self.camera_seq,
                intent_seqs={v: q for v, q in self.intent_seqs.items() if v != message.vehicle_id},
            )
        return message

    def answered(self, answers: dict[int, Actuation]) -> None:
        """Lockstep: the Intents the agents had published when they answered this tick."""
        for vehicle_id, actuation in answers.items():
            if actuation.intent_seq >= 0:
                self.intent_seqs[vehicle_id] = actuation.intent_seq


def _wait_for_central(
    shell: Shell, node: SimNode, peers: AlivePeers, sync: CentralSync, answers: dict[int, Actuation]
) -> int:
    """Lockstep: tell central the agents have answered this tick (and what they had sent it),
    and wait until it has handled it. 1 when it did not answer within central_timeout_s
    (wall time), else 0; a central that goes away is not waited for."""
    key = node.keys.tick_barrier
    barrier = TickBarrier(
        header=node.stamper.header(key, node.time_ns),
        tick=node.tick,
        sim_time_ns=node.time_ns,
        reports={v: a.report_seqs for v, a in sorted(answers.items())},
        camera_seq=sync.camera_seq,
    )
    shell.publish(key, barrier)
    deadline = time.monotonic() + node.config.central_timeout_s
    while not shell.stop.is_set() and peers.central:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            _LOG.warning("tick %d: no answer from central in time", node.tick)
            return 1
        for item in shell.drain(first_timeout_s=min(remaining, 0.05)):
            message = item.message
            if isinstance(message, TickAnswer) and message.tick == node.tick:
                sync.answer = message
                return 0
            if isinstance(message, InjectFault | Geofence):
                _log_injection(node, message)
    return 0


def _collect_until(
    shell: Shell, node: SimNode, wall_deadline: float, timing: TickTiming
) -> dict[int, Actuation]:
    answers: dict[int, Actuation] = {}
    drained = False  # behind real time, still take what has arrived
    while not shell.stop.is_set():
        remaining = wall_deadline - time.monotonic()
        if remaining <= 0 and drained:
            break
        drained = True
        for item in shell.drain(first_timeout_s=remaining if remaining > 0 else None):
            if isinstance(item.message, Actuation):
                message = item.message
                timing.answered(message.vehicle_id, message.tick, node.tick, item.arrived_s)
                answers[message.vehicle_id] = message
            elif isinstance(item.message, InjectFault | Geofence):
                _log_injection(node, item.message)
    return answers


def _log_injection(node: SimNode, message: InjectFault | Geofence) -> None:
    """Inject; a refusal is logged by the loop with the others (node.new_refusals). A
    Geofence from central: the fence the sim judges from now on."""
    if isinstance(message, Geofence):
        if node.fence.replace(message.version, message.fence):
            _LOG.info("geofence version %d judged from t=%.2f s", message.version, node.time_s)
        return
    result = node.inject(message)
    if result is not None and not isinstance(result, FaultRefusal):
        _LOG.warning("fault injected: %s", result)


if __name__ == "__main__":
    sys.exit(main())

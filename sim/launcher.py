"""`swarm up`: run a scenario as separate processes over a real Zenoh router, watch, summarise.

Starts the router, the sim, central and one agent per vehicle as child OS processes (each
with its log in the run folder), shows live progress, stops when the scenario succeeds or its
time limit passes, prints a summary and exits 0 on success. Children die with the launcher:
SIGTERM/SIGINT stop them in order, and PR_SET_PDEATHSIG stops them even if it is killed.
A child that dies is supervised (sim/supervise.py): the router and central are restarted with
the same arguments, a bounded number of times, a line each; a dead sim ends the run with its
reason; a dead agent is a vehicle lost, which the fleet handles. The children's pids are kept
in the run folder's children.json.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import msgspec

from agent.config import agent_config
from central.config import central_config
from messages.argtypes import fleet, port, positive_float, positive_int
from messages.central import Assignment
from messages.command import Command
from messages.keys import Keys
from messages.scenario import FaultSpec, Scenario, ScenarioError, load_scenario
from messages.security import KeysError, keys_fleet, prepare_run
from messages.sim import InjectFault, Truth
from messages.transport import Shell, open_session
from messages.validate import check_scenario
from messages.vehicle import Health, PathPlan, VehicleState
from sim.children import Fleet, Supervisor, wait_for_port
from sim.config import sim_config
from sim.monitor import RunMonitor
from sim.process import add_time_args
from sim.recording import (
    RECORDER_READY_S,
    add_record_args,
    recorder_args,
    recorder_lines,
    wait_for_token,
    wanted,
)
from sim.report import Reporter
from sim.verdict import read_verdict
from sim.zygote import preload_for

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "city_blocks.toml"
STOP_GRACE_S = 5.0
# after the sim's verdict the launcher still listens for the vehicles' own arrivals (an
# estimate claims one a few ticks after the truth): after a success, while the sim goes on,
# this long in sim time (at most the wall cap); after a sim that stopped, this long in wall s
SUMMARY_GRACE_SIM_S = 5.0
SUMMARY_GRACE_WALL_S = 30.0
SUMMARY_GRACE_STOPPED_S = 3.0
MAVLINK_BASE_PORT = 14540


# A lockstep run goes as fast as its processes can: faster than real time for a few ground
# robots, slower for quadrotors at 100 Hz (four of them over the 3D city: 0.46 x real time on
# this 2-core machine). The default wall limit only guards against a hung run, so in lockstep
# it allows this many wall seconds per sim second.
LOCKSTEP_WALL_PER_SIM = 4.0


def default_wall_limit_s(scenario: Scenario, lockstep: bool) -> float:
    """The wall time after which `swarm up` gives up, when --wall-timeout-s is not given."""
    per_sim = LOCKSTEP_WALL_PER_SIM if lockstep else 1.0
    return per_sim * scenario.success.time_limit_s + 60.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm up",
        description="Run a scenario: a Zenoh router, the simulator, central and one agent process "
        "per vehicle, with live progress and a summary. Exit code 0 when every target is reached.",
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario TOML file (default: the city-blocks demo)",
    )
    parser.add_argument(
        "--vehicles",
        type=positive_int,
        metavar="N",
        help="use only the first N vehicles of the scenario",
    )
    add_time_args(parser)
    parser.add_argument(
        "--port", type=port, help="router port on 127.0.0.1, 1..65535 (default: a free one)"
    )
    parser.add_argument("--fleet", type=fleet, help="fleet name (default: one of its own per run)")
    parser.add_argument(
        "--runs-dir", type=Path, default=Path("runs"), help="where run folders go (default ./runs)"
    )
    parser.add_argument(
        "--wall-timeout-s",
        type=positive_float,
        help="give up after this much wall time (default: the time limit + 60 s in real time, "
        f"{LOCKSTEP_WALL_PER_SIM:g} x it + 60 s in lockstep)",
    )
    parser.add_argument("--quiet", action="store_true", help="no live progress, summary only")
    parser.add_argument(
        "--mavlink",
        action="store_true",
        help="fly every vehicle through a PX4-compatible autopilot in the sim, as PX4 SITL: "
        "vehicle i (0-based, scenario order) on UDP base port + i, its agent on a MAVLink link "
        "there; the sim then runs in real time (the autopilots keep their own clock)",
    )
    parser.add_argument(
        "--agent-load-ms",
        type=positive_float,
        metavar="MS",
        help="testing: every agent spins this long (wall ms) in each tick, as a slower "
        "computer would (swarm agent --tick-load-ms)",
    )
    parser.add_argument(
        "--mavlink-base-port",
        type=port,
        default=MAVLINK_BASE_PORT,
        metavar="P",
        help=f"with --mavlink: the offboard ports are P + i (default {MAVLINK_BASE_PORT}, "
        "PX4 SITL's)",
    )
    add_record_args(parser)
    secure = parser.add_argument_group("security")
    secure.add_argument(
        "--secure",
        action="store_true",
        help="TLS with mutual authentication (tls/127.0.0.1:port) and the router's access "
        "control generated from the topic table; keys from --keys, or a fresh CA of the run's",
    )
    secure.add_argument(
        "--keys",
        type=Path,
        metavar="DIR",
        help="with --secure: a keys folder of `swarm keys init` (its fleet is the run's)",
    )
    return parser


def secure_configs(
    args: argparse.Namespace, run_dir: Path, fleet_name: str, scenario: Scenario
) -> dict[str, Path]:
    """With --secure: each identity's Zenoh config file (messages/security.py); else none."""
    if not args.secure:
        return {}
    return prepare_run(run_dir, fleet_name, [v.id for v in scenario.vehicles], args.keys)


def config_flag(configs: dict[str, Path], identity: str) -> list[str]:
    return ["--config", str(configs[identity])] if configs else []


def mavlink_args(args: argparse.Namespace, scenario: Scenario) -> tuple[list[str], list[list[str]]]:
    """With --mavlink: the sim's extra flags, and each agent's (scenario order) link flag:
    vehicle i's autopilot sends to base + i on 127.0.0.1, where its agent listens."""
    if not args.mavlink:
        return [], [[] for _ in scenario.vehicles]
    base = args.mavlink_base_port
    sim = ["--mavlink", "--mavlink-base-port", str(base)]  # and --realtime (see _run)
    agents = [["--link", f"udpin://127.0.0.1:{base + i}"] for i in range(len(scenario.vehicles))]
    return sim, agents


def validate(path: str, vehicles: int | None) -> tuple[Scenario, str]:
    """Load the scenario and every process's section, and check that it is possible (with
    only the first `vehicles` vehicles when given), so that errors show before anything
    starts."""
    scenario, text = load_scenario(path)
    sim_config(scenario, text, path)
    agent = agent_config(scenario, text, path)
    central_config(scenario, text, path)
    if vehicles is not None:
        if not 1 <= vehicles <= len(scenario.vehicles):
            raise ScenarioError(
                f"--vehicles {vehicles}: the scenario has {len(scenario.vehicles)} vehicles"
            )
    check_scenario(scenario, text, path, agent.inflation_margin_m, vehicles)
    return scenario, text


def trimmed(scenario: Scenario, text: str, vehicles: int | None) -> tuple[Scenario, str]:
    """The scenario with only its first `vehicles` vehicles, as a struct and as TOML text."""
    if vehicles is None or vehicles == len(scenario.vehicles):
        return scenario, text
    smaller = msgspec.structs.replace(scenario, vehicles=scenario.vehicles[:vehicles])
    return smaller, msgspec.toml.encode(smaller).decode()


def port_problem(port: int) -> str | None:
    """Why the router could not listen on `port` of 127.0.0.1 (None: it can): bound by
    another program, or not allowed."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                return f"port {port} on 127.0.0.1 is in use by another program"
            return f"port {port} on 127.0.0.1 cannot be used: {err.strerror}"
    return None


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.secure = args.secure or args.keys is not None  # --keys DIR implies --secure
    try:
        scenario, text = validate(args.scenario, args.vehicles)
    except ScenarioError as err:
        print(f"swarm up: {err}", file=sys.stderr)
        return 2
    busy = None if args.port is None else port_problem(args.port)
    if busy:
        print(
            f"swarm up: {busy}: choose another --port, or leave it out for a free one",
            file=sys.stderr,
        )
        return 2
    scenario, text = trimmed(scenario, text, args.vehicles)
    try:
        fleet_name = args.fleet or (args.secure and keys_fleet(args.keys)) or f"run{os.getpid()}"
    except KeysError as err:
        print(f"swarm up: {err}", file=sys.stderr)
        return 2
    port = args.port or free_port()
    endpoint = f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{port}"
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = args.runs_dir / f"{stamp}-{fleet_name}"
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "scenario.toml").write_text(text)
    try:
        configs = secure_configs(args, run_dir, fleet_name, scenario)
    except KeysError as err:
        print(f"swarm up: {err}", file=sys.stderr)
        return 2
    connection = {"endpoint": endpoint, "fleet": fleet_name, "launcher_pid": os.getpid()}
    if configs:
        connection["config"] = str(configs["operator"])
    (run_dir / "connection.json").write_text(json.dumps(connection))
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    reporter = Reporter(scenario, run_dir, endpoint, fleet_name, quiet=args.quiet)
    fleet = Fleet(run_dir)
    try:
        outcome = _run(
            args, scenario, run_dir, endpoint, fleet_name, port, fleet, stop, reporter, configs
        )
    finally:
        fleet.stop()
    return outcome


def _run(
    args: argparse.Namespace,
    scenario: Scenario,
    run_dir: Path,
    endpoint: str,
    fleet_name: str,
    port: int,
    fleet: Fleet,
    stop: threading.Event,
    reporter: Reporter,
    configs: dict[str, Path],
) -> int:
    common = ["--connect", endpoint, "--fleet", fleet_name]
    scenario_file = str(run_dir / "scenario.toml")
    router_args = ["--listen", endpoint, "--fleet", fleet_name, *config_flag(configs, "router")]
    fleet.preload(preload_for(scenario, bool(args.mavlink)))  # loads while the router starts
    router = fleet.start("router", "central.router", router_args)
    if not wait_for_port(port, 10.0) or router.process.poll() is not None:
        reporter.fail(f"the router did not start on {endpoint}; see {run_dir}/router.log")
        return 1
    _point_latest(args.runs_dir, run_dir)  # only a run whose router is up becomes the latest
    monitor = RunMonitor(scenario)
    try:
        operator = str(configs["operator"]) if configs else None
        session = open_session([endpoint], operator)
    except ConnectionError as err:
        reporter.fail(str(err))
        return 1
    with session:
        keys = Keys(fleet_name)
        shell = Shell(session, keys, "operator", f"up{os.getpid()}")
        shell.subscribe(keys.truth, Truth)
        shell.subscribe(keys.state_all, VehicleState)
        shell.subscribe(keys.assignment, Assignment)
        shell.subscribe(keys.faults, InjectFault)
        shell.subscribe(keys.path_all, PathPlan)
        shell.subscribe(keys.health_all, Health)
        shell.subscribe(keys.command_all, Command)
        if wanted(args) and not _start_recorder(args, fleet, session, keys, run_dir, common,
                                               configs):
            reporter.fail(f"the recorder did not start; see {run_dir}/record.log")
            return 1
        for line in recorder_lines(args, run_dir):
            reporter.console.print(f"  {line}")
        mode = ["--lockstep"] if args.lockstep and not args.mavlink else ["--realtime"]
        seed = [] if args.seed is None else ["--seed", str(args.seed)]
        sim_mavlink, agent_links = mavlink_args(args, scenario)
        verdict_file = run_dir / "verdict.json"  # the sim's own judgement: sim/verdict.py
        sim_args = [scenario_file, *mode, *seed, *common, *sim_mavlink]
        sim_args += ["--verdict", str(verdict_file)]
        fleet.start("sim", "sim", [*sim_args, *config_flag(configs, "sim")])
        state_dir = ["--state-dir", str(run_dir)]  # central's journal: a restart resumes
        central_args = [
            "--scenario", scenario_file, *state_dir, *common, *config_flag(configs, "central")
        ]
        fleet.start("central", "central", central_args)
        load = ["--tick-load-ms", str(args.agent_load_ms)] if args.agent_load_ms else []
        for vehicle, link in zip(scenario.vehicles, agent_links, strict=True):
            agent_config_flag = config_flag(configs, f"agent-{vehicle.id}")
            fleet.start(
                f"agent{vehicle.id}",
                "agent",
                ["--id", str(vehicle.id), "--scenario", scenario_file, *common, *link, *load]
                + agent_config_flag,
            )
        wall_limit = args.wall_timeout_s or default_wall_limit_s(scenario, mode == ["--lockstep"])
        supervisor = Supervisor(fleet, reporter, monitor, port)
        outcome = _watch(shell, monitor, supervisor, stop, reporter, wall_limit, verdict_file)
        shell.close()
    verdict = read_verdict(verdict_file)  # only the sim's file says what was reached
    summary = monitor.summary() | {
        "outcome": outcome,
        "run_dir": str(run_dir),
        "success": outcome == "success",
        "verdict": verdict,
        "restarts": [vars(r) for r in supervisor.restarts],
        "lost_agents": supervisor.lost_agents,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    (run_dir / "trace.json").write_text(json.dumps(monitor.trace()))
    # the sim's count; with no verdict (the run interrupted first) the vehicles' own account
    reached = (verdict["reached"], verdict["targets"]) if verdict else None
    reporter.summary(monitor, outcome, reached)
    return 0 if outcome == "success" else 1


def _watch(
    shell: Shell,
    monitor: RunMonitor,
    supervisor: Supervisor,
    stop: threading.Event,
    reporter: Reporter,
    wall_limit_s: float,
    verdict_file: Path,
) -> str:
    """Until the sim's verdict file says how the run went (what the bus says never does), the
    launcher is stopped, the wall limit passes or a child dies."""
    started = time.monotonic()
    judged_at: float | None = None
    fleet = supervisor.fleet
    kills = [f for f in monitor.scenario.faults if f.kind == "agent_killed"]
    with reporter.live() as live:
        while True:
            for item in shell.drain(first_timeout_s=0.1):
                if isinstance(item.message, InjectFault):
                    kills += _kill_fault(item.message, monitor.sim_time_s)
                    continue
                if isinstance(item.message, VehicleState):
                    supervisor.on_state()
                monitor.feed(item.message)
            for fault in [f for f in kills if monitor.sim_time_s >= f.at_s]:
                kills.remove(fault)
                if fleet.kill(f"agent{fault.vehicle}"):
                    monitor.events.append(
                        f"{monitor.sim_time_s:6.2f} s  agent {fault.vehicle} killed (fault)"
                    )
            live.update(monitor)
            verdict = read_verdict(verdict_file)
            if verdict is not None:
                # a few more seconds for the summary's details (the vehicles' last states)
                judged_at = judged_at or time.monotonic()
                sim_after_s = monitor.sim_time_s - float(verdict.get("sim_time_s", 0.0))
                waited_s = time.monotonic() - judged_at
                going_on = verdict["outcome"] == "success"
                if (
                    monitor.complete
                    or (going_on and sim_after_s > SUMMARY_GRACE_SIM_S)
                    or waited_s > (SUMMARY_GRACE_WALL_S if going_on else SUMMARY_GRACE_STOPPED_S)
                ):
                    return str(verdict["outcome"])
            if stop.is_set():
                return "interrupted"
            if time.monotonic() - started > wall_limit_s:
                return "wall timeout"
            ended = supervisor.check()
            if ended:
                return ended


def _start_recorder(
    args: argparse.Namespace,
    fleet: Fleet,
    session: Any,
    keys: Keys,
    run_dir: Path,
    common: list[str],
    configs: dict[str, Path],
) -> bool:
    """Start `swarm record` and wait for its token (its subscribers are declared by then)."""
    scenario = ["--scenario", str(run_dir / "scenario.toml")]
    extra = recorder_args(args, run_dir) + scenario + common + config_flag(configs, "operator")
    child = fleet.start("record", "central.record", extra)
    ready = wait_for_token(session, keys.alive("operator", f"record{child.process.pid}"),
                           RECORDER_READY_S)
    return ready and child.process.poll() is None


def _kill_fault(message: InjectFault, now_s: float) -> list[FaultSpec]:
    """An injected agent_killed fault, with its time made absolute (sim s); others: none."""
    fault = message.fault
    if fault.kind != "agent_killed":
        return []
    offset = now_s if message.relative else 0.0
    return [msgspec.structs.replace(fault, at_s=fault.at_s + offset)]


def _point_latest(runs_dir: Path, run_dir: Path) -> None:
    latest = runs_dir / "latest"
    try:
        if latest.is_symlink() or latest.exists():
            latest.unlink()
        latest.symlink_to(run_dir.name)
    except OSError:
        pass


def _jsonable(value: Any) -> Any:
    if isinstance(value, float):
        return None
    return str(value)


if __name__ == "__main__":
    sys.exit(main())

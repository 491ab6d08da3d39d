"""The `swarm` command: one entry point, one subcommand per process or operator action."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

SUBCOMMANDS: dict[str, tuple[str, str]] = {  # name -> ("module[:function]", help); main()
    "up": ("sim.launcher", "run a scenario: router, sim, central and one agent per vehicle"),
    "status": ("central.status", "show the vehicles and targets of a running swarm"),
    "watch": ("central.watch", "draw the live map of a running swarm in the terminal"),
    "assign": ("central.assign_cli", "allocate targets to units offline (auction, GA, routes)"),
    "bench": ("agent.avoidance.bench_cli", "benchmark onboard algorithms: DRCA against ORCA"),
    "plan": ("agent.plan_cli", "plan a MovingAI benchmark with the onboard planner, check lengths"),
    "fault": ("central.fault_cli", "inject faults at run time, list them"),
    "mode": ("central.mode_cli", "switch central's coordination mode at run time"),
    "goto": ("central.goto_cli", "send one vehicle to a point at run time"),
    "target": ("central.target_cli", "add or remove a target at run time"),
    "fence": ("central.fence_cli", "set or clear the geofence (keep-in, keep-out) at run time"),
    "hold": ("central.order_cli:hold", "stop vehicles where they are; they keep their task"),
    "land": ("central.order_cli:land", "land vehicles; their targets go to the others"),
    "resume": ("central.order_cli:resume", "let held vehicles go on with their task"),
    "release": ("central.order_cli:release", "give vehicles back to allocation, task dropped"),
    "drive": ("central.drive_cli", "drive one vehicle by hand from the keyboard (dead-man)"),
    "record": ("central.record", "record a running swarm into MCAP, or serve it live to Foxglove"),
    "replay": ("central.replay", "publish a recorded run (MCAP) over Zenoh again"),
    "plot": ("sim.plot", "draw a run: planned, true and estimated paths, deviation (PNG)"),
    "warm": ("sim.warm", "compile the planners and allocators now (numba), not at the first run"),
    "router": ("central.router", "run the embedded Zenoh router"),
    "keys": ("central.keys_cli", "make a fleet's CA and certificates (TLS, access control)"),
    "sim": ("sim.process", "run the simulator of a scenario"),
    "sitl": ("sim.sitl", "fly a scenario's vehicles by hand over MAVLink (PX4 SITL-like)"),
    "central": ("central.process", "run central (registry, allocation, status service)"),
    "agent": ("agent.process", "run the onboard agent of one vehicle"),
}


def usage() -> str:
    lines = [
        "usage: swarm COMMAND [options]   (swarm COMMAND --help for its options)",
        "",
        "zenswarm: a swarm of vehicles that find and reach targets on their own,",
        "every vehicle an agent process, all over Zenoh.",
        "",
        "commands:",
    ]
    lines += [f"  {name:<9} {help_text}" for name, (_, help_text) in SUBCOMMANDS.items()]
    lines += [
        "",
        "start here:  swarm up            (the default scenario, 4 robots, 3 targets)",
        "while it runs:  swarm watch; swarm status; swarm target add X Y; swarm hold 2",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"swarm: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module_name, _, function = SUBCOMMANDS[name][0].partition(":")
    module = importlib.import_module(module_name)
    return int(getattr(module, function or "main")(rest))


if __name__ == "__main__":
    sys.exit(main())

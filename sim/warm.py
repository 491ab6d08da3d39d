"""swarm warm: compile the numba kernels into their cache now, not at the first mission.

numba compiles a kernel the first time it is called and keeps the machine code in a cache
(next to the sources, or in $NUMBA_CACHE_DIR). Cold, that costs about 27 s for central's
allocators and 6 s for an agent's planners on this 2-core machine: a central started cold
is not up for half a minute, and a real-time run whose processes all compile at once loses
its first minute. `make test` and `make demo` run this first; deploy/install.sh --warm-cache
does the same for a vehicle. Each family compiles in a process of its own, in parallel.
Warm, the whole command takes the time of its imports (about 2 s).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from importlib.resources import files


def _allocators() -> None:
    from central.allocate import warm_up_allocators

    warm_up_allocators()


def _agent(scenario_name: str) -> None:
    from agent.config import agent_config
    from agent.factory import make_agent
    from messages.keys import Keys
    from messages.scenario import load_scenario_text

    text = files("sim").joinpath(f"scenarios/{scenario_name}").read_text()
    scenario = load_scenario_text(text, scenario_name)
    node = make_agent(scenario.vehicles[0].id, scenario, agent_config(scenario, text), Keys("warm"))
    node.warm_up()


FAMILIES: dict[str, tuple[str, Callable[[], None]]] = {
    "allocators": ("central's auction and routing", _allocators),
    "ground": ("a ground robot's planners", lambda: _agent("city_blocks.toml")),
    "flight": ("a quadrotor's 3D planner", lambda: _agent("city3d.toml")),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm warm",
        description="Compile the numba kernels (central's allocators, the ground and flight "
        "planners) into their cache, so that no process compiles them at its start. The cache "
        "is next to the sources, or in $NUMBA_CACHE_DIR; a kernel whose source changed is "
        "compiled again at its first use anyway.",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        choices=sorted(FAMILIES),
        default=sorted(FAMILIES),
        metavar="FAMILY",
        help=f"these families only ({', '.join(sorted(FAMILIES))}; default: all); one is "
        "compiled in this process, several each in a process of its own, in parallel",
    )
    parser.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)  # the children
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    chosen = sorted(set(args.only))
    start = time.monotonic()
    failed = []
    if len(chosen) == 1:
        FAMILIES[chosen[0]][1]()
    else:
        running = {
            name: subprocess.Popen([sys.executable, "-m", "sim.warm", "--quiet", "--only", name])
            for name in chosen
        }
        failed = [name for name, process in running.items() if process.wait() != 0]
    took_s = time.monotonic() - start
    if failed:
        print(f"swarm warm: {', '.join(failed)} failed to compile (above)", file=sys.stderr)
        return 1
    if args.quiet:
        return 0
    where = os.environ.get("NUMBA_CACHE_DIR") or "next to the sources"
    names = ", ".join(FAMILIES[name][0] for name in chosen)
    print(f"swarm warm: {names} compiled or found in the cache ({where}) in {took_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

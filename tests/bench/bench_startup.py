"""Benchmark: how long `swarm up` takes to bring its processes up, forked from the fork server
(sim/zygote.py) against each started by exec (`ZENSWARM_ZYGOTE=0`, the way before it, the peer).

Run: `python tests/bench/bench_startup.py [--scenario S] [--runs N]`.

What is measured, per run of `swarm up S --lockstep --quiet` to its end, alternating the two
ways: the wall time from the launch to the sim's line "all N agents and central are up"
(its log's timestamp), the whole run's wall time, and the CPU time of the launcher and all its
children (getrusage of the waited children: user + system). Nothing here asserts; the figures
are printed, the median of N runs of each.
"""

from __future__ import annotations

import argparse
import datetime
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
UP_LINE = "agents and central are up"


def children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def one_run(scenario: Path, fork: bool) -> tuple[float, float, float]:
    """(launch to all up s, whole run s, CPU s) of one `swarm up`."""
    env = os.environ | {"ZENSWARM_ZYGOTE": "1" if fork else "0"}
    with tempfile.TemporaryDirectory() as runs:
        cpu0, launched = children_cpu_s(), time.time()
        done = subprocess.run(
            [sys.executable, "-m", "central.cli", "up", str(scenario), "--lockstep", "--quiet",
             "--runs-dir", runs],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
        )
        whole_s, cpu_s = time.time() - launched, children_cpu_s() - cpu0
        if done.returncode != 0:
            raise SystemExit(f"swarm up failed ({done.returncode}): {done.stdout[-800:]}")
        sim_log = next(Path(runs).glob("*/sim.log")).read_text()
        line = next(x for x in sim_log.splitlines() if UP_LINE in x)
        stamp = datetime.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
        return stamp - launched, whole_s, cpu_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "sim/scenarios/city_blocks.toml")
    parser.add_argument("--runs", type=int, default=3, help="runs of each way (default 3)")
    args = parser.parse_args()
    figures: dict[bool, list[tuple[float, float, float]]] = {True: [], False: []}
    for index in range(args.runs):
        for fork in (False, True):
            figures[fork].append(one_run(args.scenario, fork))
            up_s, whole_s, cpu_s = figures[fork][-1]
            way = "forked" if fork else "exec  "
            line = f"up {up_s:5.2f} s, run {whole_s:5.1f} s, CPU {cpu_s:5.1f} s"
            print(f"run {index + 1} {way}: {line}", flush=True)
    print(f"{args.scenario.name}, median of {args.runs} runs each:")
    for fork, name in ((False, "exec (ZENSWARM_ZYGOTE=0)"), (True, "forked (sim/zygote.py)")):
        up, whole, cpu = (statistics.median(f[i] for f in figures[fork]) for i in range(3))
        print(f"  {name:26s} all up after {up:5.2f} s; whole run {whole:5.1f} s; CPU {cpu:5.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

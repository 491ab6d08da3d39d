"""Benchmark: the agent's footprint on a small companion computer (memory and start-up time).

Run: `python tests/bench/bench_footprint.py [--scenario FILE] [--runs N]`.

What is measured: in a fresh subprocess per run, the agent's start-up without Zenoh and
without a simulator -- import of agent.node (everything the agent's loop imports), the
scenario load, AgentNode construction and AgentNode.warm_up() (which compiles or loads the
numba planners) -- the time of each phase (time.perf_counter in the child) and, after
warm-up, the process's VmRSS and VmHWM from /proc/self/status, and VmRSS split into private
(RssAnon) and file-backed (RssFile: clean pages of shared libraries, shared between processes
and given back under memory pressure; most of it is numba's libllvmlite.so). The Zenoh
session and the process shell are left out on purpose: they are a few MB and a few ms
(zenoh's import is ~6 ms), and a router would add its own noise on a shared machine.

Cold: NUMBA_CACHE_DIR is a new empty directory (every kernel compiled). Warm: the same
directory again (kernels loaded from the cache). Goal (issue 10 item 7): RSS < 150 MB and
ready < 2 s with a warm cache. Also printed: the ten heaviest imports (python -X importtime,
cumulative) and the top allocations by module after warm-up (tracemalloc, Python heap only:
numba/LLVM native memory is not in it, which is why RSS is read from /proc).
Nothing here asserts; the figures are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = ROOT / "sim" / "scenarios" / "city_blocks.toml"
GOAL_RSS_MB = 150.0
GOAL_READY_S = 2.0

# argv: scenario, "defer" or "plain" (whether the agent process's deferral of filterpy.stats,
# messages.lazy_imports, is applied: the before/after of this issue in one run)
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
if sys.argv[2] == "defer":
    from messages.lazy_imports import defer_filterpy_stats
    defer_filterpy_stats()
import agent.node
from agent.config import agent_config
from messages.keys import Keys
from messages.scenario import load_scenario
t1 = time.perf_counter()
scenario, text = load_scenario(sys.argv[1])
config = agent_config(scenario, text)
node = agent.node.AgentNode(scenario.vehicles[0].id, scenario, config, Keys("bench"))
t2 = time.perf_counter()
node.warm_up()
t3 = time.perf_counter()
status = dict(line.split(":", 1) for line in open("/proc/self/status") if ":" in line)
kb = lambda name: float(status[name].split()[0])
by_mapping, name = {}, "?"
for line in open("/proc/self/smaps"):
    fields = line.split()
    if not fields[0].endswith(":"):
        name = fields[5].rsplit("/", 1)[-1] if len(fields) > 5 else "[anonymous]"
    elif fields[0] == "Rss:":
        by_mapping[name] = by_mapping.get(name, 0) + int(fields[1]) / 1024
print(json.dumps({"import_s": t1 - t0, "construct_s": t2 - t1, "warm_up_s": t3 - t2,
    "ready_s": t3 - t0, "rss_mb": kb("VmRSS") / 1024, "hwm_mb": kb("VmHWM") / 1024,
    "anon_mb": kb("RssAnon") / 1024, "file_mb": kb("RssFile") / 1024,
    "scipy_stats": "scipy.stats" in sys.modules,
    "mappings_mb": sorted(by_mapping.items(), key=lambda kv: -kv[1])[:5]}))
"""

TRACE = r"""
import sys, tracemalloc
tracemalloc.start()
if sys.argv[2] == "defer":
    from messages.lazy_imports import defer_filterpy_stats
    defer_filterpy_stats()
import agent.node
from agent.config import agent_config
from messages.keys import Keys
from messages.scenario import load_scenario
scenario, text = load_scenario(sys.argv[1])
config = agent_config(scenario, text)
node = agent.node.AgentNode(scenario.vehicles[0].id, scenario, config, Keys("bench"))
node.warm_up()
snapshot = tracemalloc.take_snapshot()
total = sum(s.size for s in snapshot.statistics("filename"))
by_package = {}
for stat in snapshot.statistics("filename"):
    name = stat.traceback[0].filename
    if "site-packages/" in name:
        part = name.split("site-packages/")[1].split("/")[0]
    elif name.startswith("<frozen"):
        part = "module code (importlib)"
    else:
        part = "zenswarm" if "/agent/" in name or "/messages/" in name else "python stdlib"
    by_package[part] = by_package.get(part, 0) + stat.size
print(f"tracemalloc: {total / 2**20:.1f} MB on the Python heap after warm-up")
for part, size in sorted(by_package.items(), key=lambda kv: -kv[1])[:8]:
    print(f"  {part:<26} {size / 2**20:6.1f} MB")
"""


# Peers: bare interpreters importing only libraries, for scale (same figures, same machine).
PEERS = {
    "python -c 'import numpy, scipy'": "import numpy, scipy",
    "+ the scipy parts the agent uses": "import numpy, scipy.linalg, scipy.ndimage, scipy.special",
    "python -c 'import numba'": "import numba",
}
PEER_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
exec(sys.argv[1])
t1 = time.perf_counter()
status = dict(line.split(":", 1) for line in open("/proc/self/status") if ":" in line)
print(json.dumps({"import_s": t1 - t0, "rss_mb": float(status["VmRSS"].split()[0]) / 1024}))
"""


def print_peers() -> None:
    print("peers (a bare interpreter importing only these):")
    for label, code in PEERS.items():
        result = subprocess.run(
            [sys.executable, "-c", PEER_CHILD, code],
            capture_output=True,
            text=True,
            check=True,
            timeout=120,
            cwd=ROOT,
        )
        r = json.loads(result.stdout)
        print(f"  {label:<36} import {r['import_s']:.2f} s   RSS {r['rss_mb']:.0f} MB")


def run_child(
    code: str, scenario: Path, cache_dir: Path, variant: str, *extra: str
) -> subprocess.CompletedProcess[str]:
    env = os.environ | {"NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, *extra, "-c", code, str(scenario), variant],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
        cwd=ROOT,
    )


def heaviest_imports(
    scenario: Path, cache_dir: Path, variant: str, count: int = 12
) -> list[tuple[float, str]]:
    """(cumulative s, module) of the heaviest imports, heaviest first."""
    result = run_child(CHILD, scenario, cache_dir, variant, "-X", "importtime")
    rows = []
    for line in result.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cumulative, name = line.split("|")
        if cumulative.strip().isdigit():
            rows.append((int(cumulative) / 1e6, name.rstrip()))
    rows.sort(reverse=True)
    return rows[:count]


def measure(scenario: Path, variant: str, runs: int) -> tuple[dict, dict, list[dict]]:
    """(cold, median warm, every warm run) of one variant, on a fresh numba cache."""
    with tempfile.TemporaryDirectory(prefix="zenswarm-numba-") as tmp:
        cache = Path(tmp)
        cold = json.loads(run_child(CHILD, scenario, cache, variant).stdout)
        warm_runs = [json.loads(run_child(CHILD, scenario, cache, variant).stdout)]
        warm_runs += [
            json.loads(run_child(CHILD, scenario, cache, variant).stdout) for _ in range(runs - 1)
        ]
    warm = sorted(warm_runs, key=lambda r: r["ready_s"])[len(warm_runs) // 2]
    return cold, warm, warm_runs


def print_variant(name: str, cold: dict, warm: dict, warm_runs: list[dict]) -> None:
    print(f"{name} (scipy.stats imported: {warm['scipy_stats']}):")
    for label, r in (("cold cache", cold), ("warm cache", warm)):
        print(
            f"  {label}: import {r['import_s']:.2f}  construct {r['construct_s']:.2f}  "
            f"warm_up {r['warm_up_s']:.2f}  ready {r['ready_s']:.2f} s   "
            f"RSS {r['rss_mb']:.0f} MB (private {r['anon_mb']:.0f}, file-backed "
            f"{r['file_mb']:.0f})  peak {r['hwm_mb']:.0f} MB"
        )
    top = ", ".join(f"{name} {mb:.0f}" for name, mb in warm["mappings_mb"])
    print(f"  warm cache, RSS by mapping (MB): {top}")
    print("  warm ready, every run: " + " ".join(f"{r['ready_s']:.2f}" for r in warm_runs))
    ok_rss, ok_ready = warm["rss_mb"] < GOAL_RSS_MB, warm["ready_s"] < GOAL_READY_S
    print(
        f"  goal RSS < {GOAL_RSS_MB:.0f} MB: {'met' if ok_rss else 'NOT met'}; "
        f"ready < {GOAL_READY_S:.0f} s warm: {'met' if ok_ready else 'NOT met'}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    parser.add_argument("--runs", type=int, default=3, help="warm runs (the median is kept)")
    args = parser.parse_args()
    print(f"agent start-up on {args.scenario.name}: phases in s; RSS and peak RSS in MB")
    variants = {"plain": "as the library imports", "defer": "the agent process (deferred stats)"}
    for variant, name in variants.items():
        print_variant(name, *measure(args.scenario, variant, args.runs))
    print_peers()
    with tempfile.TemporaryDirectory(prefix="zenswarm-numba-") as tmp:
        cache = Path(tmp)
        run_child(CHILD, args.scenario, cache, "defer")  # fill the cache
        print("heaviest imports of the agent process (cumulative s, warm cache):")
        for seconds, module in heaviest_imports(args.scenario, cache, "defer"):
            print(f"  {seconds:5.2f} {module}")
        print(run_child(TRACE, args.scenario, cache, "defer").stdout.rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())

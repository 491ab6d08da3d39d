"""Benchmark: one distributed bidding round with every agent a separate process.

Run: `python tests/bench/bench_bidding.py [--agents N] [--rounds R]`. Starts a real Zenoh
router and N agent processes (the many-targets scenario's map) on 127.0.0.1, then acts as
central: publishes a BidRequest naming k targets and times until every agent's Bid is in,
for k = 1 and k = 12 (each agent plans its own path to every target named). Prints the
median and 95th percentile round times. Asserts nothing about time.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import zenoh

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from messages.central import BidRequest, TargetInfo  # noqa: E402
from messages.codec import encode  # noqa: E402
from messages.header import Header  # noqa: E402
from messages.keys import Keys  # noqa: E402
from messages.scenario import load_scenario  # noqa: E402
from messages.transport import client_config  # noqa: E402
from messages.vehicle import Bid  # noqa: E402
from sim.launcher import free_port, wait_for_port  # noqa: E402

SCENARIO = ROOT / "sim" / "scenarios" / "many_targets.toml"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agents", type=int, default=6)
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    scenario, _ = load_scenario(SCENARIO)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    fleet = f"bench{os.getpid()}"
    common = ["--connect", endpoint, "--fleet", fleet, "--log-level", "WARNING"]
    children = [
        subprocess.Popen(
            [sys.executable, "-m", "central.router", "--listen", endpoint],
            cwd=ROOT,
            start_new_session=True,
        )
    ]
    try:
        wait_for_port(port, 10.0)
        vehicle_ids = [v.id for v in scenario.vehicles][: args.agents]
        for vid in vehicle_ids:
            children.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "agent",
                        "--id",
                        str(vid),
                        "--scenario",
                        str(SCENARIO),
                        *common,
                    ],
                    cwd=ROOT,
                    start_new_session=True,
                )
            )
        run_rounds(endpoint, Keys(fleet), vehicle_ids, scenario, args.rounds)
    finally:
        for child in children:
            os.killpg(child.pid, signal.SIGTERM)
        for child in children:
            child.wait(timeout=10)
    return 0


def run_rounds(
    endpoint: str, keys: Keys, vehicle_ids: list[int], scenario: object, rounds: int
) -> None:
    targets = [TargetInfo(target_id=t.id, x_m=t.x_m, y_m=t.y_m) for t in scenario.targets]  # type: ignore[attr-defined]
    decode = msgspec.msgpack.Decoder(Bid).decode
    lock = threading.Lock()
    answered: dict[int, set[int]] = {}
    done = threading.Event()

    with zenoh.open(client_config([endpoint])) as session:

        def on_bid(sample: zenoh.Sample) -> None:
            bid = decode(sample.payload.to_bytes())
            with lock:
                got = answered.setdefault(bid.round_id, set())
                got.add(bid.vehicle_id)
                if len(got) == len(vehicle_ids):
                    done.set()

        session.declare_subscriber(keys.bid_all, on_bid)
        time.sleep(3.0)  # agents up and subscribed (the first round also warms their planners)
        round_id = 0
        for count in (1, len(targets)):
            times = []
            for _ in range(rounds + 1):
                round_id += 1
                done.clear()
                request = BidRequest(
                    header=Header(stamp_ns=0, sender="bench/0", seq=round_id),
                    round_id=round_id,
                    targets=tuple(targets[:count]),
                )
                began = time.perf_counter()
                session.put(keys.bid_request, encode(request))
                if not done.wait(10.0):
                    print(f"round {round_id}: only {len(answered.get(round_id, ()))} bids")
                    continue
                times.append(time.perf_counter() - began)
            times = times[1:]  # the first round of each size loads compiled code
            times.sort()
            p95 = times[min(len(times) - 1, int(0.95 * len(times)))]
            print(
                f"{len(vehicle_ids)} agents, {count:>2} targets per request: median "
                f"{statistics.median(times) * 1000:6.2f} ms, p95 {p95 * 1000:6.2f} ms "
                f"over {len(times)} rounds (request out -> every bid in)"
            )


if __name__ == "__main__":
    sys.exit(main())

"""Forged, well-formed messages from an extra Zenoh session into a running `swarm up`.

Each kind of wrong input of issue 11 (NaN, off the map, unknown ids, far stamps, replays,
wrong senders, a jumping command id, and forged Truth, Assignment and VehicleState claiming
every arrival) is published on the keys the processes subscribe to, early in a lockstep run
of the default scenario (its last target late, LATE_T3_S). Every process must stay alive and
count each as rejected (their Diagnostics queryables), central must reassign nothing because
of them, and the run's verdict must be the sim's own: `swarm up` goes on after the forged
arrival claims and ends with what the sim's verdict.json says.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from messages.central import Assignment, BidRequest, CentralStatus, TargetInfo
from messages.codec import encode
from messages.command import GoTo
from messages.diag import Diagnostics
from messages.header import Header
from messages.keys import Keys
from messages.scenario import load_scenario
from messages.sim import Actuation, CameraFrame, Fix, TruePose, TrueTarget, Truth
from messages.transport import client_config, query_one
from messages.vehicle import Mode, VehicleState
from sim.launcher import free_port, wait_for_port
from tests.integration.conftest import DEFAULT_SCENARIO, Processes, read_summary, wait_until

pytestmark = pytest.mark.integration
HOUR_NS = 3600 * 10**9
COUNTED_WITHIN_S = 30.0  # a bound on a loaded process's backlog, not on the refusal itself
FORGED_SEQ = 10**6  # above any real sequence number of this short run
# T3 appears this late (the default scenario: 8 s), so that the run outlasts the counting: a
# lockstep run does not wait for central, and a starved central (the suite's load) was still
# working through the forgeries when T3's arrival ended the run (seen once in make test)
LATE_T3_S = 16.0


def late_scenario(folder: Path) -> Path:
    """The default scenario with T3 appearing at LATE_T3_S."""
    text = DEFAULT_SCENARIO.read_text()
    old = 'id = "T3"\nx_m = 2.2\ny_m = 3.8\nappear_at_s = 8.0'
    assert old in text, "the default scenario's T3 changed: update this test"
    path = folder / "late_t3.toml"
    path.write_text(text.replace(old, old.replace("8.0", f"{LATE_T3_S}")))
    return path


class Forger:
    """Publishes forged messages; each forged sample gets a sequence number of its own."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session, self.seq = session, FORGED_SEQ

    def header(self, sender: str, stamp_ns: int) -> Header:
        self.seq += 1
        return Header(stamp_ns=stamp_ns, sender=sender, seq=self.seq)

    def put(self, key: str, message: Any) -> None:
        # blocking, not Zenoh's default DROP: on a loaded machine a dropped forgery was never
        # refused, and its refusal was missed from the counts (a false failure, seen once)
        block = zenoh.CongestionControl.BLOCK
        self.session.put(key, encode(message), congestion_control=block)


def vehicle_state(header: Header, vehicle_id: int, visited: tuple[str, ...] = ()) -> VehicleState:
    return VehicleState(
        header=header,
        vehicle_id=vehicle_id,
        x_m=1.0,
        y_m=1.0,
        yaw_rad=0.0,
        speed_mps=0.0,
        turn_rate_radps=0.0,
        position_std_m=0.01,
        carrot_x_m=1.0,
        carrot_y_m=1.0,
        mode=Mode.ARRIVED,
        visited_ids=visited,
    )


def frame(header: Header, capture_ns: int, *fixes: Fix) -> CameraFrame:
    return CameraFrame(header=header, capture_ns=capture_ns, fixes=fixes, position_std_m=0.01)


def forge_everything(forger: Forger, keys: Keys, now_ns: int, tick: int) -> None:
    """One of each kind. past_ns: a stamp a little behind the sim's, so that the real
    streams (whose seq is lower than the forged one's) are heard after it (admission.py)."""
    past_ns = max(0, now_ns - 10**9)
    nan_target = TargetInfo(target_id="T1", x_m=math.nan, y_m=1.0)
    far_target = TargetInfo(target_id="T1", x_m=500.0, y_m=1.0)
    for info in (nan_target, far_target):
        header = forger.header("central/0", past_ns)
        forger.put(keys.bid_request, BidRequest(header=header, round_id=99, targets=(info,)))
    for command_id, x_m in ((5, math.nan), (10**9, 9.0)):  # NaN; a jumping command id
        header = forger.header("central/0", past_ns)
        goto = GoTo(
            header=header, vehicle_id=1, command_id=command_id, target_id="X", x_m=x_m, y_m=1.0
        )
        forger.put(keys.command(1), goto)
    for fix, capture_ns in (
        (Fix(object_kind="target", object_id="T2", x_m=math.nan, y_m=1.0), past_ns),
        (Fix(object_kind="target", object_id="T2", x_m=500.0, y_m=1.0), past_ns),
        (Fix(object_kind="target", object_id="FAKE", x_m=5.0, y_m=3.0), past_ns),
        (Fix(object_kind="target", object_id="T2", x_m=5.0, y_m=3.0), now_ns + HOUR_NS),
    ):
        forger.put(keys.camera, frame(forger.header("sim/0", past_ns), capture_ns, fix))
    forger.put(keys.state(99), vehicle_state(forger.header("agent/99", 2**62), 99))
    forger.put(keys.state(99), vehicle_state(forger.header("agent/99", past_ns), 99))
    for sender, stamp_ns in (("agent/2", past_ns), ("agent/1", now_ns + HOUR_NS)):
        claim = vehicle_state(forger.header(sender, stamp_ns), 1, ("T1", "T2", "T3"))
        forger.put(keys.state(1), claim)
    nan_duty = Actuation(
        header=forger.header("agent/1", past_ns),
        tick=tick,
        vehicle_id=1,
        duty_left=math.nan,
        duty_right=0.0,
    )
    forger.put(keys.actuation(1), nan_duty)
    foreign = Actuation(
        header=forger.header("agent/2", past_ns),
        tick=tick,
        vehicle_id=1,
        duty_left=1.0,
        duty_right=1.0,
    )
    forger.put(keys.actuation(1), foreign)


def forge_arrivals(forger: Forger, keys: Keys, tick: int, scenario_path: Path) -> None:
    """What made the old `swarm up` print success: an Assignment of every target to vehicle
    1, Truths with it on each target, and its states claiming each arrival (stamped an hour
    ahead, which central refuses but the launcher's bus monitor takes)."""
    scenario, _ = load_scenario(scenario_path)
    ids = tuple(t.id for t in scenario.targets)
    assignment = Assignment(
        header=forger.header("central/0", 0),
        round_id=99,
        target_id=ids[0],
        vehicle_id=1,
        bids={},
        free_vehicles=(1,),
        routes={1: ids},
        method="routes",
    )
    forger.put(keys.assignment, assignment)
    for index, target in enumerate(scenario.targets):
        truth = Truth(
            header=forger.header("sim/0", 0),
            tick=tick + 1 + index,
            sim_time_ns=0,
            vehicles=(TruePose(vehicle_id=1, x_m=target.x_m, y_m=target.y_m, yaw_rad=0.0),),
            targets=tuple(
                TrueTarget(target_id=t.id, x_m=t.x_m, y_m=t.y_m, appeared=True)
                for t in scenario.targets
            ),
        )
        forger.put(keys.truth, truth)
        claim = vehicle_state(forger.header("agent/1", HOUR_NS + index), 1, ids[: index + 1])
        forger.put(keys.state(1), claim)


def diagnostics(session: zenoh.Session, keys: Keys) -> dict[str, Diagnostics]:
    found = {}
    decode = msgspec.msgpack.Decoder(Diagnostics).decode
    for reply in session.get(keys.diag_all, timeout=2.0):
        if reply.ok is not None:
            diag = decode(reply.ok.payload.to_bytes())
            found[f"{diag.role}/{diag.process_id}"] = diag
    return found


def rose(before: Diagnostics, after: Diagnostics) -> Counter[tuple[str, str]]:
    """(key suffix, reason) -> rejections added between the two."""
    added: Counter[tuple[str, str]] = Counter()
    for key, reasons in after.rejected_reasons.items():
        for reason, count in reasons.items():
            old = before.rejected_reasons.get(key, {}).get(reason, 0)
            if count > old:
                added[(key.split("/", 2)[2], reason)] = count - old
    return added


def test_forged_input_changes_nothing(processes: Processes, tmp_path: Path) -> None:
    port, fleet = free_port(), "forged"
    keys, endpoint = Keys(fleet), f"tcp/127.0.0.1:{port}"
    runs, scenario = tmp_path / "runs", late_scenario(tmp_path)
    up = processes.start(
        "up",
        "-m",
        "central.cli",
        "up",
        str(scenario),
        "--lockstep",
        "--quiet",
        "--port",
        str(port),
        "--fleet",
        fleet,
        "--runs-dir",
        str(runs),
    )
    assert wait_for_port(port, 30.0), processes.log("up")
    with zenoh.open(client_config([endpoint])) as session:
        truths: list[Truth] = []
        raw: dict[str, list[bytes]] = {"state": [], "camera": []}
        decode_truth = msgspec.msgpack.Decoder(Truth).decode
        session.declare_subscriber(
            keys.truth, lambda s: truths.append(decode_truth(s.payload.to_bytes()))
        )
        session.declare_subscriber(
            keys.state(1), lambda s: raw["state"].append(s.payload.to_bytes())
        )
        session.declare_subscriber(
            keys.camera, lambda s: raw["camera"].append(s.payload.to_bytes())
        )
        roles = {"central/0", "sim/0", "agent/1", "agent/2", "agent/3", "agent/4"}
        wait_until(lambda: roles <= set(diagnostics(session, keys)), 90, "every process")
        wait_until(lambda: truths and raw["state"] and raw["camera"], 60, "the sim to tick")
        before = diagnostics(session, keys)
        now = truths[-1]
        # early, 10 s of sim time before T3 appears: the sim's verdict cannot come soon after
        assert now.sim_time_ns < (LATE_T3_S - 10) * 10**9, "the run went too fast to forge in time"
        forger = Forger(session)
        forge_everything(forger, keys, now.sim_time_ns, now.tick)
        forge_arrivals(forger, keys, now.tick, scenario)
        first_state, first_frame = raw["state"][0], raw["camera"][0]
        wait_until(lambda: len(raw["state"]) > 5 and len(raw["camera"]) > 5, 30, "newer ones")
        session.put(keys.state(1), first_state)  # replays of real samples, now old
        session.put(keys.camera, first_frame)
        time.sleep(2.0)
        verdict_file = next(runs.glob("*/verdict.json"), None)
        assert up.poll() is None and verdict_file is None, "the forged arrivals ended the run"
        # every process still answers (a dead one never would; a starved one, loaded by the
        # forgeries and the suite, may miss one 2 s query: asked again for COUNTED_WITHIN_S)
        alive = wait_until(lambda: (d := diagnostics(session, keys)) and roles <= set(d) and d,
                           COUNTED_WITHIN_S, "every process to answer after the forgeries")
        assert isinstance(alive, dict)
        after: dict[str, Diagnostics] = alive
        # central's view now, while the run surely goes on (a lockstep run may end during the
        # wait for the counts below)
        status = query_one(session, keys.central_status, CentralStatus, 2.0)
        launcher = next(k for k in after if k.startswith("operator/up"))
        expected = {
            "agent/1": [
                ("central/bid_request", "invalid"),
                ("central/bid_request", "off_map"),
                ("vehicle/1/command", "invalid"),
                ("vehicle/1/command", "command_jump"),
                ("camera/fixes", "invalid"),
                ("camera/fixes", "stamp"),
                ("camera/fixes", "replay"),
            ],
            "central/0": [
                ("camera/fixes", "invalid"),
                ("camera/fixes", "off_map"),
                ("camera/fixes", "unknown"),
                ("camera/fixes", "stamp"),
                ("camera/fixes", "replay"),
                ("vehicle/99/state", "invalid"),
                ("vehicle/99/state", "unknown"),
                ("vehicle/1/state", "sender"),
                ("vehicle/1/state", "stamp"),
                ("vehicle/1/state", "replay"),
            ],
            "sim/0": [("sim/1/actuation", "invalid"), ("sim/1/actuation", "sender")],
            launcher: [
                ("vehicle/99/state", "invalid"),
                ("vehicle/1/state", "sender"),
                ("vehicle/1/state", "replay"),
            ],
        }
        # a loaded process may still be working through its inbox when the forgeries have just
        # gone out (seen: central, starved, had not yet reached the last of them): read the
        # counts again, for at most COUNTED_WITHIN_S, until each expected refusal is in them
        deadline = time.monotonic() + COUNTED_WITHIN_S
        while True:
            added = {name: rose(before.get(name, after[name]), after[name]) for name in after}
            if time.monotonic() > deadline or all(
                added.get(name, Counter())[w] >= 1
                for name, wanted in expected.items()
                for w in wanted
            ):
                break
            time.sleep(0.5)
            newer = diagnostics(session, keys)
            if roles <= set(newer):  # all of them (the run may have ended: keep the last)
                after = newer
        report = {name: dict(sorted(c.items())) for name, c in added.items() if c}
        print(
            "rejections caused by the forged messages:",
            json.dumps(
                {n: {f"{k} {r}": v for (k, r), v in c.items()} for n, c in report.items()}, indent=1
            ),
        )
        assert roles <= set(after), "a process stopped answering"
        for name, wanted in expected.items():
            missing = [w for w in wanted if added.get(name, Counter())[w] < 1]
            assert not missing, (name, missing, report.get(name))
        assert status is not None
        assert {v.vehicle_id for v in status.vehicles} == {1, 2, 3, 4}  # no vehicle 99
        assert all(v.alive for v in status.vehicles)  # nobody made to look silent
        assert {t.target_id for t in status.targets} <= {"T1", "T2", "T3"}  # no FAKE
        assert not [w for w in status.warnings if "reassigned" in w], status.warnings
        up.wait(timeout=240)
    summary = read_summary(next(p for p in runs.iterdir() if p.is_dir() and not p.is_symlink()))
    verdict = summary["verdict"]
    assert verdict is not None and summary["outcome"] == verdict["outcome"] == "success"
    assert up.returncode == 0
    for name, judged in verdict["per_target"].items():  # truly reached, by real vehicles
        assert judged["reached_s"] is not None and judged["visitors_s"], name


def run_fuzzed(
    processes: Processes,
    tmp_path: Path,
    count: int,
    max_s: float,
    scenario: Path = DEFAULT_SCENARIO,
    pace: str = "--lockstep",
) -> None:
    """`swarm up` on `scenario` with `count` fuzzed samples early in the run, sent in chunks
    with the processes' Diagnostics read after each until they settle. The run may end before
    the last: a chunk whose counts had not settled by then is left out of the share (some of
    its refusals may never have been counted: seen when the run ended during the first)."""
    from tests.integration.fuzz import fuzz, subscribed_keys

    port, fleet = free_port(), "fuzzed"
    keys, runs = Keys(fleet), tmp_path / "runs"
    up = processes.start(
        "up",
        "-m",
        "central.cli",
        "up",
        str(scenario),
        pace,
        "--quiet",
        "--port",
        str(port),
        "--fleet",
        fleet,
        "--runs-dir",
        str(runs),
    )
    assert wait_for_port(port, 30.0), processes.log("up")
    vehicles = tuple(v.id for v in load_scenario(scenario)[0].vehicles)
    with zenoh.open(client_config([f"tcp/127.0.0.1:{port}"])) as session:
        roles = {"central/0", "sim/0"} | {f"agent/{v}" for v in vehicles}
        wait_until(lambda: roles <= set(diagnostics(session, keys)), 90, "every process")
        before = diagnostics(session, keys)
        targets = subscribed_keys(keys, vehicles)
        sent, after, chunk = 0, before, min(count, 5_000)
        per_key: Counter[str] = Counter()
        started = time.monotonic()

        def running() -> bool:  # the sim's verdict ends the run: its children then go
            return up.poll() is None and next(runs.glob("*/verdict.json"), None) is None

        counted = 0  # samples of the chunks whose refusals were all in when the counts settled
        while sent < count and running() and time.monotonic() - started < max_s:
            done = fuzz(session, targets, chunk, seed=11 + sent, max_s=max_s)
            sent += done
            found: dict[str, Diagnostics] = {}
            settled = -1
            for _ in range(30):  # until every process answers and its counts stop rising
                found = diagnostics(session, keys)
                total = sum(sum(d.rejected.values()) for d in found.values())
                if roles <= set(found) and total == settled:
                    break
                if not running():  # ended with this chunk's counts maybe not all in
                    found = {}
                    break
                settled = total
                time.sleep(0.5)
            else:
                found = {}
            if not found:  # this chunk is left out of the share: it may be in no count yet
                assert not running(), "a process stopped answering, or its counts never settled"
                break
            per_key.update(
                {k: done // len(targets) + (i < done % len(targets)) for i, k in enumerate(targets)}
            )
            counted, after = counted + done, found
        expected = rejected = 0
        for name, diag in after.items():
            old = before.get(name, diag)
            for key in per_key:
                if key in diag.received or key in diag.rejected:  # it subscribes to it
                    expected += per_key[key]
                    rejected += diag.rejected.get(key, 0) - old.rejected.get(key, 0)
        share = rejected / max(expected, 1)
        print(
            f"fuzz: {sent} samples sent on {len(targets)} keys, {counted} of them before the "
            f"counts settled with the run going on; of their {expected} deliveries {rejected} "
            f"were counted by the live processes as rejected ({100 * share:.2f} %)"
        )
        assert counted > 0, "the run ended before any fuzzed chunk's counts settled"
        assert share >= 0.99
        up.wait(timeout=600)
    summary = read_summary(next(p for p in runs.iterdir() if p.is_dir() and not p.is_symlink()))
    assert up.returncode == 0 and summary["outcome"] == "success", summary["outcome"]

"""The sim's own verdict on a run, from its true state only: nothing published on the bus
(an Assignment, a VehicleState's visited_ids, a Truth) can change it.

A target is reached when, after it appeared, as many distinct vehicles as it needs units
(1, or a rendezvous' k) have truly been within reach radius of it: `[success]
reach_radius_m` for one unit; for k units, who meet on the corners of a ring around it
(central/assignment/slots.py), the reach radius plus the widest ring central may choose
(RING_WIDENINGS[-1] x the ring's circumradius). A target for named vehicles counts only
those. With central's return_to_base, the run is complete when, besides, every vehicle that
reached a target stands truly within reach radius of its start, at rest (and a quadrotor on
the ground). Safe: no contact of any kind, no crash and no true position inside a keep-out
zone of the geofence (sim/fence.py), as the sim counted them.

The launcher (sim/launcher.py) ends the run and sets its exit code from the verdict file the
sim writes (`swarm sim --verdict FILE`), not from what it hears on the bus.
Referee is pure (no I/O, no clock); VerdictFile writes what it says, once, atomically.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from central.assignment.slots import RING_WIDENINGS, ring_radius_m, slot_spacing_m
from messages.scenario import Scenario, TargetSpec, largest_body_radius_m
from messages.sim import Truth
from sim.spotting import SpottingJudge

NS = 1e9
AT_REST_M = 1e-3  # moved less than this (m) over one tick: standing still
ON_GROUND_M = 0.05  # a quadrotor's true height (m) at most this: on the ground


@dataclass
class TargetJudgement:
    spec: TargetSpec
    radius_m: float
    visitors_s: dict[int, float] = field(default_factory=dict)  # vehicle -> first time within
    reached_s: float | None = None


class Referee:
    """Watches the sim's Truth tick by tick (`observe`) and says how the run went."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.radius_m = scenario.success.reach_radius_m
        spacing_m = slot_spacing_m(largest_body_radius_m(scenario))
        self.targets = {
            t.id: TargetJudgement(
                t, self.radius_m + RING_WIDENINGS[-1] * ring_radius_m(t.units, spacing_m)
            )
            for t in scenario.targets
        }
        self.starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
        self.flying = {v.id for v in scenario.vehicles if v.kind == "quadrotor"}
        self.home_required = bool(scenario.central.get("return_to_base", False))
        self.spotting = SpottingJudge(scenario)  # surveillance: every free agent spotted
        self.truth: Truth | None = None
        self._previous: dict[int, tuple[float, float]] = {}
        self._at_rest: set[int] = set()
        self.ended = False  # the sim stopped stepping (past its time limit)

    @property
    def sim_time_s(self) -> float:
        return self.truth.sim_time_ns / NS if self.truth else 0.0

    def observe(self, truth: Truth) -> None:
        now_s = truth.sim_time_ns / NS
        appeared = {t.target_id for t in truth.targets if t.appeared}
        self._at_rest = {
            p.vehicle_id
            for p in truth.vehicles
            if p.vehicle_id in self._previous
            and math.dist(self._previous[p.vehicle_id], (p.x_m, p.y_m)) < AT_REST_M
            and (p.vehicle_id not in self.flying or p.z_m <= ON_GROUND_M)
        }
        self._previous = {p.vehicle_id: (p.x_m, p.y_m) for p in truth.vehicles}
        self.truth = truth
        self.spotting.observe(truth)
        for target_id, judgement in self.targets.items():
            if target_id not in appeared or judgement.reached_s is not None:
                continue
            spec = judgement.spec
            for pose in truth.vehicles:
                if spec.for_vehicles and pose.vehicle_id not in spec.for_vehicles:
                    continue
                if math.hypot(pose.x_m - spec.x_m, pose.y_m - spec.y_m) <= judgement.radius_m:
                    judgement.visitors_s.setdefault(pose.vehicle_id, now_s)
            if len(judgement.visitors_s) >= spec.units:
                judgement.reached_s = now_s

    def reached(self) -> list[str]:
        return [t for t, j in self.targets.items() if j.reached_s is not None]

    def _home(self) -> bool:
        visitors = {v for j in self.targets.values() for v in j.visitors_s}
        poses = {p.vehicle_id: p for p in self.truth.vehicles} if self.truth else {}
        return all(
            v in poses
            and v in self._at_rest
            and math.dist(self.starts[v], (poses[v].x_m, poses[v].y_m)) <= self.radius_m
            for v in visitors
        )

    @property
    def complete(self) -> bool:
        if len(self.reached()) != len(self.targets) or not self.spotting.complete:
            return False
        return not self.home_required or self._home()

    @property
    def safe(self) -> bool:
        truth = self.truth
        if truth is None:
            return True
        no_contact = truth.collisions == 0 and truth.vehicle_contact_count == 0
        return no_contact and not truth.crashes and truth.fence_violations == 0

    @property
    def timed_out(self) -> bool:
        return self.ended or self.sim_time_s >= self.scenario.success.time_limit_s

    @property
    def outcome(self) -> str | None:
        """"success", "contact" (complete, not safe), "time limit", or None while running."""
        if self.complete:
            return "success" if self.safe else "contact"
        if self.timed_out:
            return "time limit"
        return None

    def verdict(self) -> dict[str, Any]:
        """What the sim writes: the outcome and, per target, who truly reached it and when."""
        return {
            "outcome": self.outcome,
            "sim_time_s": self.sim_time_s,
            "reached": len(self.reached()),
            "targets": len(self.targets),
            "safe": self.safe,
            "fence_violations": self.truth.fence_violations if self.truth else 0,
            "spotted_s": dict(self.spotting.spotted_s),
            "per_target": {
                t: {
                    "reached_s": j.reached_s,
                    "visitors_s": {str(v): s for v, s in j.visitors_s.items()},
                    "radius_m": j.radius_m,
                }
                for t, j in self.targets.items()
            },
        }


class VerdictFile:
    """Feeds the sim's outputs to a Referee and writes its verdict to `path` once it has an
    outcome (or when `close` is called without one): JSON, written to a temporary file and
    renamed, so a reader never sees half of it. path None: judge, write nothing."""

    def __init__(self, referee: Referee, path: str | None) -> None:
        self.referee, self.path, self.written = referee, path, False

    def observe(self, outputs: Sequence[tuple[str, Any]]) -> None:
        for _key, message in outputs:
            if isinstance(message, Truth):
                self.referee.observe(message)
        if not self.written and self.referee.outcome is not None:
            self.write()

    def close(self) -> None:
        """The sim has stopped stepping: write the verdict if it is not written yet."""
        if not self.written:
            self.referee.ended = True
            self.write()

    def write(self) -> None:
        self.written = True
        if self.path is None:
            return
        target = Path(self.path)
        temporary = target.with_name(f".{target.name}.tmp")
        temporary.write_text(json.dumps(self.referee.verdict(), indent=2))
        os.replace(temporary, target)


def read_verdict(path: Path) -> dict[str, Any] | None:
    """The verdict the sim wrote at `path`; None while there is none (or it cannot be read)."""
    try:
        found = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return found if isinstance(found, dict) and found.get("outcome") else None

"""The invariants of a chaos run, checked at every event (fault or kill of central) on what the
run recorded, and at the end (issue 11). Pure: records in, a verdict out.

Checked post hoc per event window (everything recorded up to the event's sim time), from
sources other than the decision being judged wherever the run has one:

- double assignment: no target, not yet reached, in two vehicles' plans at once. Plans are
  rebuilt from central's Assignments (summary.json, each stamped in sim time: a vehicle whose
  bid was used has the newest route, empty if it has none), the plans it logs as it tells
  them ("t=... s: vehicle N plan [...]": also a unit left out of a round, or one that gave a
  target up for want of progress) and its "targets [...] reassigned" warnings (a vehicle
  lost, critical or not back after a restart: its plan is emptied); the end is checked
  against central's journal.
- double visit: no target claimed by two vehicles (each agent's own visited_ids, heard live),
  and no target with two arrivals judged by the sim's truth (summary.json arrivals_s).
- contacts: the sim's own counts (Truth: vehicle contacts and obstacle or edge collisions),
  taken live at the event's tick.
- at the end: every target that appeared is reached (summary.json: its assignee said so
  and the sim's truth agreed; or the sim's own verdict, verdict.json: a vehicle truly was
  there, as when one reaches it without knowing and is then landed on it) or reported
  failed by central ("target X left unassigned: why" in central.log).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

LOST = re.compile(r"t=(-?\d+\.\d) s: vehicle (\d+): (.+?); targets (\[.*?\]) reassigned")
PLANNED = re.compile(r"t=(-?\d+\.\d+) s: vehicle (\d+) plan (\[.*?\])$", re.MULTILINE)
UNASSIGNED = re.compile(r"target (\S+) left unassigned: (.+)$", re.MULTILINE)
LOG_ROUNDING_S = 0.05  # central's warnings give sim time to 0.1 s: a loss may be that much early


@dataclass
class Live:
    """What the test heard during the run. snapshots: event sim time (s) -> the Truth counts at
    the first tick at or after it: {"sim_time_s", "vehicle_contacts", "collisions"}.
    claims: target -> vehicle -> sim time (s) it first listed the target in visited_ids.
    kills: (sim time s, pid) of each SIGKILL of central; settled_s: the sim time (s) at which
    the restarted central said it had settled (every journaled vehicle heard again, or given up)."""

    snapshots: dict[float, dict[str, float]] = field(default_factory=dict)
    claims: dict[str, dict[int, float]] = field(default_factory=dict)
    kills: list[tuple[float, int]] = field(default_factory=list)
    settled_s: list[float] = field(default_factory=list)
    sim_time_s: float = 0.0
    vehicle_contacts: int = 0
    collisions: int = 0


@dataclass
class Window:
    """The invariants up to one event."""

    t_s: float
    what: str
    double_assignments: list[tuple[float, str, list[int]]]
    double_claims: list[str]
    double_arrivals: list[str]
    vehicle_contacts: int
    collisions: int

    @property
    def ok(self) -> bool:
        return not (
            self.double_assignments
            or self.double_claims
            or self.double_arrivals
            or self.vehicle_contacts
            or self.collisions
        )


@dataclass
class Verdict:
    windows: list[Window]
    done: list[str]
    failed: dict[str, str]  # reported failed: target -> central's reason
    lost: list[str]  # appeared, neither reached nor reported failed
    journal_double: list[str]  # targets in two vehicles' plans in central's final journal
    final: Window

    @property
    def ok(self) -> bool:
        return (
            all(w.ok for w in self.windows)
            and self.final.ok
            and not self.lost
            and not self.journal_double
        )

    def line(self) -> str:
        doubles = len({t for w in [*self.windows, self.final] for _, t, _ in w.double_assignments})
        return (
            f"events {len(self.windows)}, done {len(self.done)}, failed {len(self.failed)}, "
            f"lost {len(self.lost)}, double assignments {doubles}, double claims "
            f"{len(self.final.double_claims)}, double arrivals {len(self.final.double_arrivals)}, "
            f"vehicle contacts {self.final.vehicle_contacts}, collisions {self.final.collisions}"
        )


def plan_changes(summary: dict[str, Any], central_log: str) -> list[tuple[float, int, list[str]]]:
    """(sim time s, vehicle, its new plan) in time order: Assignment routes, and the losses
    central warned of (an emptied plan, placed before an assignment of the same tick)."""
    changes: list[tuple[float, int, int, list[str]]] = []
    for assignment in summary["assignments"]:
        t_s = assignment["header"]["stamp_ns"] / 1e9
        routes = assignment["routes"]
        # every unit whose bid was used gets its route, an empty one if routes leave it out
        # (central/decide.py: a plan command to each of them); the others keep theirs
        for vehicle in sorted({*assignment["bids"], *routes}, key=int):
            changes.append((t_s, 1, int(vehicle), list(routes.get(vehicle, ()))))
    for match in PLANNED.finditer(central_log):
        plan = [t.strip(" '") for t in match.group(3).strip("[]").split(",") if t.strip()]
        changes.append((float(match.group(1)), 1, int(match.group(2)), plan))
    for match in LOST.finditer(central_log):
        changes.append((float(match.group(1)) - LOG_ROUNDING_S, 0, int(match.group(2)), []))
    changes.sort(key=lambda c: (c[0], c[1]))
    return [(t, v, plan) for t, _, v, plan in changes]


def double_assignments(
    changes: list[tuple[float, int, list[str]]],
    reached_s: dict[str, float],
    until_s: float,
    claims: dict[str, dict[int, float]] | None = None,
) -> list[tuple[float, str, list[int]]]:
    """(sim time, target, vehicles) each time an unreached target is in two plans at once.
    A target a vehicle has claimed as visited (claims: target -> vehicle -> sim time) is out
    of its plan from then on (central drops it there)."""
    claims = claims or {}
    plans: dict[int, list[str]] = {}
    found = []
    for index, (t_s, vehicle, plan) in enumerate(changes):
        if t_s > until_s:
            break
        plans[vehicle] = plan
        if index + 1 < len(changes) and changes[index + 1][0] == t_s:
            continue  # one decision changes several plans at once: judge it whole
        holders: dict[str, list[int]] = {}
        for v, p in plans.items():
            for target in p:
                if claims.get(target, {}).get(v, float("inf")) <= t_s:
                    continue
                if reached_s.get(target, float("inf")) > t_s:
                    holders.setdefault(target, []).append(v)
        found += [(t_s, tgt, vs) for tgt, vs in sorted(holders.items()) if len(vs) > 1]
    return found


def _double_claims(live: Live, until_s: float) -> list[str]:
    return sorted(
        t for t, by in live.claims.items() if sum(1 for s in by.values() if s <= until_s) > 1
    )


def _double_arrivals(summary: dict[str, Any], until_s: float) -> list[str]:
    """Targets (one unit each in a chaos run) with arrivals of two vehicles by until_s."""
    return sorted(
        t["target_id"]
        for t in summary["targets"]
        if sum(1 for s in t["arrivals_s"].values() if s <= until_s) > 1
    )


def _window(
    t_s: float,
    what: str,
    changes: list[tuple[float, int, list[str]]],
    reached: dict[str, float],
    summary: dict[str, Any],
    live: Live,
    counts: dict[str, float],
) -> Window:
    return Window(
        t_s,
        what,
        double_assignments(changes, reached, t_s, live.claims),
        _double_claims(live, t_s),
        _double_arrivals(summary, t_s),
        int(counts["vehicle_contacts"]),
        int(counts["collisions"]),
    )


PARKED_M = 0.3  # reach radius 0.2 m + a body radius 0.09 m: the assignee cannot get there


def parked_on(summary: dict[str, Any], trace: dict[str, Any]) -> dict[str, int]:
    """Targets not reached at the end with a vehicle that is not their assignee standing on
    them (its last true position within PARKED_M): target -> that vehicle. The known product
    bug (a vehicle stopped on a target it lost blocks the unit the target went to)."""
    found = {}
    for target in summary["targets"]:
        if target["reached_s"] is not None or target["appeared_s"] is None:
            continue
        for vehicle, track in trace["vehicles"].items():
            if int(vehicle) in target["vehicle_ids"] or not track["true"]:
                continue
            _t, x_m, y_m = track["true"][-1]
            if math.hypot(x_m - target["x_m"], y_m - target["y_m"]) <= PARKED_M:
                found[target["target_id"]] = int(vehicle)
    return found


def judge(
    events: list[tuple[float, str]],
    summary: dict[str, Any],
    central_log: str,
    live: Live,
    journal_plans: dict[int, list[str]],
    journal_reached: set[str],
    truth_reached: set[str] | None = None,
) -> Verdict:
    """The verdict of a run: one window per event that happened (its sim time reached), and
    the end. events: (sim time s, what) of every fault and kill of central."""
    reached = {t["target_id"]: t["reached_s"] for t in summary["targets"] if t["reached_s"]}
    changes = plan_changes(summary, central_log)
    windows = [
        _window(t_s, what, changes, reached, summary, live, live.snapshots[t_s])
        for t_s, what in sorted(events)
        if t_s in live.snapshots
    ]
    end = {
        "vehicle_contacts": max(live.vehicle_contacts, summary["vehicle_contact_count"]),
        "collisions": max(live.collisions, summary["collisions"]),
    }
    final = _window(summary["sim_time_s"], "end", changes, reached, summary, live, end)
    failed = {m.group(1): m.group(2) for m in UNASSIGNED.finditer(central_log)}
    appeared = [t["target_id"] for t in summary["targets"] if t["appeared_s"] is not None]
    done = [t for t in appeared if t in reached or t in (truth_reached or set())]
    failed = {t: why for t, why in failed.items() if t in appeared and t not in done}
    lost = [t for t in appeared if t not in done and t not in failed]
    holders: dict[str, list[int]] = {}
    for vehicle, plan in journal_plans.items():
        for target in plan:
            if target not in journal_reached:
                holders.setdefault(target, []).append(vehicle)
    journal_double = sorted(t for t, vs in holders.items() if len(vs) > 1)
    return Verdict(windows, done, failed, lost, journal_double, final)

"""A point-mass swarm for testing and benchmarking avoiders (no Zenoh, no clock inside).

Every agent is a disc (2D) or sphere (3D) of radius_m that moves at the commanded velocity for
dt_s (no acceleration limit, as in RVO2's examples). Its preferred motion is straight to its
goal at max speed; its carrot is position + lookahead * direction to the goal (the goal itself
when nearer), the preferred speed min(max speed, distance / dt) so that it does not overshoot.
It drives towards the returned carrot at the returned speed. Within arrive_tolerance_m of its
goal it parks there: velocity 0, still an obstacle to the others (as in RVO2's Circle).

Neighbours: the max_neighbours nearest within neighbour_range_m, with their state of this
step (synchronous update: all agents decide on the same snapshot, then all move).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from agent.avoidance.types import Avoider, Neighbour, OwnVehicle

# RVO2's Circle example: 250 agents of radius 1.5 on a circle of radius 200.
RVO2_CIRCLE_AGENTS = 250
RVO2_CIRCLE_RADIUS_OVER_AGENT = 200.0 / 1.5
_MAX_PLACEMENT_TRIES = 10_000


@dataclass(frozen=True)
class Scenario:
    """Agents' starts and goals (N, D) in metres, their radius (m), max speed (m/s), dt (s);
    optionally each agent's own cruise speed (N,) m/s (<= max) and priority (N,)."""

    name: str
    starts_m: np.ndarray
    goals_m: np.ndarray
    radius_m: float = 0.09
    max_speed_mps: float = 0.35
    dt_s: float = 0.05
    cruise_mps: np.ndarray | None = None
    priority: np.ndarray | None = None

    def cruise(self, i: int) -> float:
        return self.max_speed_mps if self.cruise_mps is None else float(self.cruise_mps[i])

    @property
    def free_flight_s(self) -> np.ndarray:
        """Each agent's time alone: straight-line distance / cruise speed, s."""
        speeds = np.array([self.cruise(i) for i in range(len(self.starts_m))])
        return np.linalg.norm(self.goals_m - self.starts_m, axis=1) / speeds


def circle_radius_m(n: int, agent_radius_m: float) -> float:
    """Circle radius that gives n agents the density n / (R / r)^2 of RVO2's Circle."""
    return agent_radius_m * RVO2_CIRCLE_RADIUS_OVER_AGENT * float(np.sqrt(n / RVO2_CIRCLE_AGENTS))


def circle(n: int, radius_m: float = 0.09, dim: int = 2, circle_m: float | None = None) -> Scenario:
    """n agents evenly on a circle (in the z = 0 plane in 3D) swap to the antipodal point."""
    big = circle_radius_m(n, radius_m) if circle_m is None else circle_m
    angles = 2 * np.pi * np.arange(n) / n
    starts = np.zeros((n, dim))
    starts[:, 0], starts[:, 1] = big * np.cos(angles), big * np.sin(angles)
    return Scenario("circle", starts, -starts, radius_m)


def crossing(
    n: int, rng: np.random.Generator, side_m: float = 8.0, radius_m: float = 0.09
) -> Scenario:
    """n agents start on the sides of a square of side side_m and cross to the opposite side.

    Start on a random side at a random place; goal on the opposite side at a random place.
    Starts and goals are at least 3 radii apart (rejection sampling, bounded).
    """
    starts: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    half = side_m / 2
    for _ in range(_MAX_PLACEMENT_TRIES):
        if len(starts) == n:
            break
        side = int(rng.integers(4))
        a, b = rng.uniform(-half, half, size=2)
        start, goal = _on_side(side, a, half), _on_side((side + 2) % 4, b, half)
        if all(np.linalg.norm(start - s) >= 3 * radius_m for s in starts + goals) and all(
            np.linalg.norm(goal - g) >= 3 * radius_m for g in goals + starts
        ):
            starts.append(start)
            goals.append(goal)
    if len(starts) < n:
        raise ValueError(f"cannot place {n} agents of radius {radius_m} m on a {side_m} m square")
    return Scenario("crossing", np.array(starts), np.array(goals), radius_m)


def _on_side(side: int, along_m: float, half_m: float) -> np.ndarray:
    return [
        np.array([-half_m, along_m]),
        np.array([along_m, -half_m]),
        np.array([half_m, along_m]),
        np.array([along_m, half_m]),
    ][side]


@dataclass(frozen=True)
class RunResult:
    """Outcome of one run.

    arrival_s: each agent's arrival time, s (nan: not within the cap). min_separation_m: the
    smallest centre distance minus the sum of radii over all pairs and steps, m (< 0: overlap).
    cap_s: the run stops there. avoid_s: total time spent in the avoider by the given clock, s
    (0 without clock); avoid_calls: number of avoider calls. positions_m: (T + 1, N, D) every
    step's positions when recorded, else None.
    """

    arrival_s: np.ndarray
    min_separation_m: float
    cap_s: float
    free_flight_s: np.ndarray
    avoid_s: float
    avoid_calls: int
    positions_m: np.ndarray | None = None

    @property
    def deadlocked(self) -> bool:
        return bool(np.isnan(self.arrival_s).any())

    @property
    def completion_ratio(self) -> float:
        """Time until the last agent arrived over the longest free-flight time (inf if not)."""
        if self.deadlocked:
            return float("inf")
        return float(np.max(self.arrival_s) / np.max(self.free_flight_s))


@dataclass(frozen=True)
class SimSettings:
    """lookahead_m: carrot distance; arrive_tolerance_m; neighbour_range_m, max_neighbours:
    what each agent hears of; cap_factor: the run stops at cap_factor x the longest
    free-flight time (+ 5 s); an agent not arrived by then counts as deadlocked."""

    lookahead_m: float = 0.3
    arrive_tolerance_m: float = 0.01
    neighbour_range_m: float = 2.0
    max_neighbours: int = 16
    cap_factor: float = 3.0


def simulate(
    scenario: Scenario,
    make_avoider: Callable[[int], Avoider],
    settings: SimSettings | None = None,
    clock: Callable[[], float] | None = None,
    record: bool = False,
) -> RunResult:
    """Run every agent with its own avoider (make_avoider(agent index)) until all arrive."""
    cfg = settings or SimSettings()
    n = len(scenario.starts_m)
    position = scenario.starts_m.astype(float).copy()
    velocity = np.zeros_like(position)
    arrival = np.full(n, np.nan)
    stuck = np.zeros(n, bool)
    avoiders = [make_avoider(i) for i in range(n)]
    free = scenario.free_flight_s
    cap_s = cfg.cap_factor * float(np.max(free)) + 5.0
    min_sep = _min_separation(position, scenario.radius_m)
    avoid_s, calls, step = 0.0, 0, 0
    trace = [position.copy()] if record else []
    while np.isnan(arrival).any() and step * scenario.dt_s < cap_s:
        now = step * scenario.dt_s
        tree = cKDTree(position)
        command = np.zeros_like(position)
        for i in (int(index) for index in np.flatnonzero(np.isnan(arrival))):
            own, carrot, preferred = _own(scenario, cfg, i, position, velocity)
            neighbours = _neighbours(
                tree,
                cfg,
                i,
                position,
                velocity,
                arrival,
                stuck,
                now,
                scenario.priority,
                scenario.radius_m,
            )
            began = clock() if clock else 0.0
            result = avoiders[i].step(own, carrot, preferred, neighbours, now)
            avoid_s += (clock() - began) if clock else 0.0
            calls += 1
            stuck[i] = result.stuck
            command[i] = _toward(position[i], result.carrot_m, result.speed_mps, scenario.dt_s)
        velocity = command
        position = position + velocity * scenario.dt_s
        step += 1
        if record:
            trace.append(position.copy())
        min_sep = min(min_sep, _min_separation(position, scenario.radius_m))
        reached = np.isnan(arrival) & (
            np.linalg.norm(position - scenario.goals_m, axis=1) <= cfg.arrive_tolerance_m
        )
        arrival[reached] = step * scenario.dt_s
        velocity[reached] = 0.0
    positions = np.array(trace) if record else None
    return RunResult(arrival, min_sep, cap_s, free, avoid_s, calls, positions)


def _own(
    scenario: Scenario, cfg: SimSettings, i: int, position: np.ndarray, velocity: np.ndarray
) -> tuple[OwnVehicle, np.ndarray, float]:
    to_goal = scenario.goals_m[i] - position[i]
    distance = float(np.linalg.norm(to_goal))
    carrot = position[i] + to_goal * min(1.0, cfg.lookahead_m / max(distance, 1e-12))
    preferred = min(scenario.cruise(i), distance / scenario.dt_s)
    priority = 0 if scenario.priority is None else int(scenario.priority[i])
    own = OwnVehicle(i, position[i].copy(), velocity[i].copy(), priority, scenario.radius_m)
    return own, carrot, preferred


def _neighbours(
    tree: cKDTree,
    cfg: SimSettings,
    i: int,
    position: np.ndarray,
    velocity: np.ndarray,
    arrival: np.ndarray,
    stuck: np.ndarray,
    now: float,
    priority: np.ndarray | None,
    radius_m: float,
) -> list[Neighbour]:
    k = min(cfg.max_neighbours + 1, len(position))
    distances, indices = tree.query(position[i], k=k, distance_upper_bound=cfg.neighbour_range_m)
    found = [
        int(j)
        for j, d in zip(np.atleast_1d(indices), np.atleast_1d(distances), strict=True)
        if np.isfinite(d) and j != i
    ]
    return [
        Neighbour(
            j,
            position[j],
            velocity[j],
            now,
            priority=0 if priority is None else int(priority[j]),
            body_radius_m=radius_m,
            stuck=bool(stuck[j]),
            parked=not np.isnan(arrival[j]),
        )
        for j in found
    ]


def _toward(position: np.ndarray, carrot: np.ndarray, speed: float, dt_s: float) -> np.ndarray:
    offset = carrot - position
    distance = float(np.linalg.norm(offset))
    if distance < 1e-12:
        return np.zeros_like(position)
    return offset / distance * min(speed, distance / dt_s)


def _min_separation(position: np.ndarray, radius_m: float) -> float:
    return float(np.min(pdist(position))) - 2 * radius_m if len(position) > 1 else np.inf

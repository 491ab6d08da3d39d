"""One benchmark run of an avoidance method on a point-mass scenario, as a row of figures.

DRCA runs in agent.avoidance.pointmass; ORCA in RVO2's own simulator (PyPI `pyrvo`, RVO2's
C++ core), with the same agents, dt, preferred velocities, neighbour range and count, arrival
rule and cap. ORCA's radius is r + margin / 2, so that its pairwise separation equals DRCA's
r_i + r_j + separation_margin_m; both are judged against the true radius r.

step_us: mean avoidance cost per vehicle per step, microseconds of wall-clock time: for DRCA
the Drca.step calls (neighbour lists are built outside the timing); for ORCA do_step / N,
which includes RVO2's own neighbour search (kd-tree).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.distance import pdist

from agent.avoidance.drca import Drca
from agent.avoidance.pointmass import RunResult, Scenario, SimSettings, simulate
from agent.avoidance.types import AvoidanceParams, Neighbour, OwnVehicle

METHODS = ("drca", "orca")


class PeerMissing(RuntimeError):
    """The ORCA peer (pyrvo) is not installed."""


@dataclass(frozen=True)
class Row:
    method: str
    scenario: str
    n: int
    completion_ratio: float
    min_separation_m: float
    radius_m: float
    deadlocked: bool
    step_us: float
    arrived: int
    cap_s: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def run(method: str, scenario: Scenario, params: AvoidanceParams, settings: SimSettings) -> Row:
    """Run one method on one scenario and summarise it."""
    if method == "drca":
        result = simulate(scenario, lambda i: Drca(params), settings, clock=time.perf_counter)
    elif method == "orca":
        result = simulate_orca(scenario, params, settings)
    else:
        raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")
    return Row(
        method,
        scenario.name,
        len(scenario.starts_m),
        result.completion_ratio,
        result.min_separation_m,
        scenario.radius_m,
        result.deadlocked,
        1e6 * result.avoid_s / max(result.avoid_calls, 1),
        int(np.count_nonzero(~np.isnan(result.arrival_s))),
        result.cap_s,
    )


def _pyrvo() -> Any:
    try:
        import pyrvo  # the peer is optional: `pip install zenswarm[bench]`
    except ImportError as error:
        raise PeerMissing(
            "ORCA needs the PyPI package pyrvo (RVO2's core): pip install pyrvo, "
            "or the project's `bench` extra"
        ) from error
    return pyrvo


def simulate_orca(scenario: Scenario, params: AvoidanceParams, settings: SimSettings) -> RunResult:
    """The same scenario in RVO2 (2D only); arrived agents stay as in RVO2's Circle."""
    if scenario.starts_m.shape[1] != 2:
        raise ValueError("ORCA (RVO2) is 2D only")
    pyrvo = _pyrvo()
    n, dt = len(scenario.starts_m), scenario.dt_s
    radius = scenario.radius_m + params.separation_margin_m / 2
    sim = pyrvo.RVOSimulator(
        dt,
        settings.neighbour_range_m,
        settings.max_neighbours,
        params.horizon_s,
        params.horizon_s,
        radius,
        scenario.max_speed_mps,
    )
    for start in scenario.starts_m:
        sim.add_agent([float(start[0]), float(start[1])])
    free = scenario.free_flight_s
    cap_s = settings.cap_factor * float(np.max(free)) + 5.0
    arrival = np.full(n, np.nan)
    position = scenario.starts_m.astype(float).copy()
    min_sep = float(pdist(position).min()) - 2 * scenario.radius_m
    spent, step = 0.0, 0
    while np.isnan(arrival).any() and step * dt < cap_s:
        for i in range(n):
            to_goal = scenario.goals_m[i] - position[i]
            distance = float(np.linalg.norm(to_goal))
            speed = 0.0 if not np.isnan(arrival[i]) else min(scenario.cruise(i), distance / dt)
            v = to_goal / distance * speed if distance > 1e-12 else np.zeros(2)
            sim.set_agent_pref_velocity(i, [float(v[0]), float(v[1])])
        began = time.perf_counter()
        sim.do_step()
        spent += time.perf_counter() - began
        step += 1
        position = np.array([sim.get_agent_position(i).to_tuple() for i in range(n)])
        min_sep = min(min_sep, float(pdist(position).min()) - 2 * scenario.radius_m)
        reached = np.isnan(arrival) & (
            np.linalg.norm(position - scenario.goals_m, axis=1) <= settings.arrive_tolerance_m
        )
        arrival[reached] = step * dt
    return RunResult(arrival, min_sep, cap_s, free, spent, step * n)


def cost_with_neighbours(method: str, neighbours: int, repeats: int, seed: int) -> float:
    """Mean cost of one vehicle's avoidance step with `neighbours` neighbours all in range
    and on collision courses, microseconds (DRCA: Drca.step; ORCA: do_step / agents)."""
    rng = np.random.default_rng(seed)
    around = rng.uniform(-0.6, 0.6, size=(neighbours, 2)) + np.array([0.8, 0.0])
    velocity = np.tile([-0.3, 0.0], (neighbours, 1)) + rng.uniform(-0.05, 0.05, (neighbours, 2))
    if method == "drca":
        own = OwnVehicle(0, np.zeros(2), np.array([0.35, 0.0]))
        others = [Neighbour(j + 1, around[j], velocity[j], 0.0) for j in range(neighbours)]
        drca = Drca()
        began = time.perf_counter()
        for _ in range(repeats):
            drca.step(own, np.array([0.3, 0.0]), 0.35, others, 0.0)
        return 1e6 * (time.perf_counter() - began) / repeats
    pyrvo = _pyrvo()
    sim = pyrvo.RVOSimulator(0.05, 5.0, neighbours, 3.0, 3.0, 0.105, 0.35)
    for point in np.vstack([[0.0, 0.0], around]):
        sim.add_agent([float(point[0]), float(point[1])])
    for i, v in enumerate(np.vstack([[0.35, 0.0], velocity])):
        sim.set_agent_pref_velocity(i, [float(v[0]), float(v[1])])
    began = time.perf_counter()
    for _ in range(repeats):
        sim.do_step()
    return 1e6 * (time.perf_counter() - began) / repeats / (neighbours + 1)

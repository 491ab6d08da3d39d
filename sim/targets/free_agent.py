"""Free agents: targets that drive through the map in random arcs at variable speeds
(paper section II.C.3), never through an obstacle and never out of the map.

Model: a unicycle (x_m, y_m, yaw_rad) in the world frame, yaw counter-clockwise from +x.
An arc is a commanded pair (speed_mps, turn_rate_radps) held for a random duration
(exponential, mean ``arc_mean_s``); speeds are drawn uniformly in [min_speed_mps, max_speed_mps],
turn rates uniformly in [-arc_turn_rate_radps, arc_turn_rate_radps] (gentle arcs; the full
max_turn_rate_radps is kept for avoidance). The actual speed moves
towards the arc's speed at most ``max_accel_mps2`` per second; the turn rate is applied at once
(it is bounded, so the heading changes by at most max_turn_rate_radps * dt per step).

Keeping clear, in two layers:
1. Look-ahead: the arc is rolled forward over ``lookahead_s``; when it would come closer than
   ``clearance_m`` to a box or the map edge, the agent switches to a candidate turn rate in
   [-max, max]: the one nearest the arc's own among those whose roll-out keeps clearance_m,
   else the one with the largest clearance; it keeps it for the rest of the arc's time and
   slows towards min_speed_mps.
2. Guard: a step that would end closer than ``clearance_m / 2`` is not taken; the agent stops
   (speed 0, the one place where the acceleration bound is broken) and turns on the spot at
   the candidate turn rate. Turning on the spot does not move it, so every position the agent
   ever takes has clearance >= clearance_m / 2 > 0: it is never inside an obstacle.
The clearance is the exact Euclidean distance to the nearest box (0 inside) and to the map's
edges, so the guarantee does not depend on a grid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from messages.scenario import MapSpec

# Candidate turn rates tried by the look-ahead, as fractions of the maximum.
_CANDIDATE_FRACTIONS = np.linspace(-1.0, 1.0, 9)
# Points per look-ahead roll-out.
_LOOKAHEAD_SAMPLES = 6
# Step of the central differences of the clearance (m).
_GRADIENT_STEP_M = 1e-3
# Below this turn rate (rad/s) an arc is integrated as a straight segment.
_STRAIGHT_RADPS = 1e-9


@dataclass(frozen=True)
class FreeAgentParams:
    """Tunables of a free agent; speeds m/s, rates rad/s, times s, distances m (all > 0)."""

    min_speed_mps: float = 0.2
    max_speed_mps: float = 1.0
    max_turn_rate_radps: float = 0.8
    arc_turn_rate_radps: float = 0.25
    max_accel_mps2: float = 0.5
    arc_mean_s: float = 3.0
    clearance_m: float = 0.4
    lookahead_s: float = 1.5

    def __post_init__(self) -> None:
        if not 0.0 < self.min_speed_mps <= self.max_speed_mps:
            raise ValueError("need 0 < min_speed_mps <= max_speed_mps")
        if not 0.0 <= self.arc_turn_rate_radps <= self.max_turn_rate_radps:
            raise ValueError("need 0 <= arc_turn_rate_radps <= max_turn_rate_radps")
        for name in ("max_turn_rate_radps", "max_accel_mps2", "arc_mean_s", "clearance_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0")


@dataclass(frozen=True)
class FreeAgentState:
    """One free agent. Position m, yaw rad, speed m/s, turn rate rad/s; the arc's commanded
    speed and turn rate, and the time left on it (s)."""

    target_id: int
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float = 0.0
    turn_rate_radps: float = 0.0
    arc_speed_mps: float = 0.0
    arc_turn_rate_radps: float = 0.0
    arc_remaining_s: float = 0.0


@dataclass(frozen=True)
class BoxWorld:
    """The map as exact geometry: [0, width_m] x [0, height_m] and boxes (N, 4) rows of
    (xmin_m, ymin_m, xmax_m, ymax_m)."""

    width_m: float
    height_m: float
    boxes: np.ndarray

    @classmethod
    def from_map(cls, world: MapSpec) -> BoxWorld:
        """All boxes of a scenario map, known or not (a target does not care what we know)."""
        rows = [(b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m) for b in world.obstacles]
        return cls(world.width_m, world.height_m, np.array(rows, dtype=float).reshape(-1, 4))

    @classmethod
    def from_boxes(
        cls, width_m: float, height_m: float, boxes: Sequence[tuple[float, float, float, float]]
    ) -> BoxWorld:
        return cls(width_m, height_m, np.array(boxes, dtype=float).reshape(-1, 4))

    def clearance_m(self, points_xy: np.ndarray) -> np.ndarray:
        """Distance (m) of each point (K, 2) to the nearest box (0 inside) or map edge
        (negative outside the map)."""
        pts = np.atleast_2d(np.asarray(points_xy, dtype=float))
        x, y = pts[:, 0], pts[:, 1]
        edge = np.minimum.reduce([x, y, self.width_m - x, self.height_m - y])
        if self.boxes.shape[0] == 0:
            return edge
        b = self.boxes
        dx = np.maximum.reduce(
            [b[:, 0] - x[:, None], np.zeros((len(x), len(b))), x[:, None] - b[:, 2]]
        )
        dy = np.maximum.reduce(
            [b[:, 1] - y[:, None], np.zeros((len(y), len(b))), y[:, None] - b[:, 3]]
        )
        return np.minimum(edge, np.hypot(dx, dy).min(axis=1))


def _roll(
    x_m: float, y_m: float, yaw_rad: float, speed_mps: float, rate_radps: float, t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact unicycle arc: positions and yaw after times t_s (array) at constant speed/rate."""
    yaw = yaw_rad + rate_radps * t_s
    if abs(rate_radps) < _STRAIGHT_RADPS:
        return (
            x_m + speed_mps * t_s * math.cos(yaw_rad),
            y_m + speed_mps * t_s * math.sin(yaw_rad),
            yaw,
        )
    radius = speed_mps / rate_radps
    x = x_m + radius * (np.sin(yaw) - math.sin(yaw_rad))
    y = y_m - radius * (np.cos(yaw) - math.cos(yaw_rad))
    return x, y, yaw


def _arc_clearance(
    state: FreeAgentState, speed: float, rate: float, params: FreeAgentParams, world: BoxWorld
) -> float:
    t_s = np.linspace(0.0, params.lookahead_s, _LOOKAHEAD_SAMPLES)[1:]
    x, y, _ = _roll(state.x_m, state.y_m, state.yaw_rad, speed, rate, t_s)
    return float(world.clearance_m(np.column_stack([x, y])).min())


def _best_turn_rate(
    state: FreeAgentState, speed: float, params: FreeAgentParams, world: BoxWorld
) -> float:
    """The candidate turn rate nearest the arc's among those whose look-ahead keeps
    clearance_m; when none does, the one with the largest clearance (first on ties)."""
    rates = _CANDIDATE_FRACTIONS * params.max_turn_rate_radps
    roll_speed = max(speed, params.min_speed_mps)
    scores = np.array([_arc_clearance(state, roll_speed, r, params, world) for r in rates])
    safe = scores >= params.clearance_m
    if safe.any():
        gaps = np.where(safe, np.abs(rates - state.arc_turn_rate_radps), np.inf)
        return float(rates[int(np.argmin(gaps))])
    return float(rates[int(np.argmax(scores))])


def _escape_turn_rate(
    state: FreeAgentState, params: FreeAgentParams, dt_s: float, world: BoxWorld
) -> float:
    """Turn rate (rad/s) that turns the heading towards the direction in which the clearance
    grows fastest (central differences), at most max_turn_rate_radps and no overshoot."""
    h = _GRADIENT_STEP_M
    probes = np.array(
        [
            [state.x_m + h, state.y_m],
            [state.x_m - h, state.y_m],
            [state.x_m, state.y_m + h],
            [state.x_m, state.y_m - h],
        ]
    )
    c = world.clearance_m(probes)
    ascent_rad = math.atan2(c[2] - c[3], c[0] - c[1])
    error = (ascent_rad - state.yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
    return float(np.clip(error / dt_s, -params.max_turn_rate_radps, params.max_turn_rate_radps))


def _new_arc(
    state: FreeAgentState, params: FreeAgentParams, rng: np.random.Generator
) -> FreeAgentState:
    return replace(
        state,
        arc_speed_mps=float(rng.uniform(params.min_speed_mps, params.max_speed_mps)),
        arc_turn_rate_radps=float(rng.uniform(-1.0, 1.0) * params.arc_turn_rate_radps),
        arc_remaining_s=float(rng.exponential(params.arc_mean_s)),
    )


def step(
    state: FreeAgentState,
    params: FreeAgentParams,
    dt_s: float,
    rng: np.random.Generator,
    world: BoxWorld,
) -> FreeAgentState:
    """Advance one free agent by dt_s seconds (> 0); returns the new state."""
    if state.arc_remaining_s <= 0.0:
        state = _new_arc(state, params, rng)
    dv_max = params.max_accel_mps2 * dt_s
    speed = float(np.clip(state.arc_speed_mps, state.speed_mps - dv_max, state.speed_mps + dv_max))
    rate = state.arc_turn_rate_radps
    if (
        _arc_clearance(state, max(speed, params.min_speed_mps), rate, params, world)
        < params.clearance_m
    ):
        rate = _best_turn_rate(state, speed, params, world)
        speed = max(state.speed_mps - dv_max, min(params.min_speed_mps, speed))
        state = replace(state, arc_turn_rate_radps=rate, arc_speed_mps=params.min_speed_mps)
    x, y, yaw = _roll(state.x_m, state.y_m, state.yaw_rad, speed, rate, np.array([dt_s]))
    if world.clearance_m(np.array([[x[0], y[0]]]))[0] < 0.5 * params.clearance_m:
        # Guard: stay put and turn on the spot towards the clearance's ascent.
        rate = _escape_turn_rate(state, params, dt_s, world)
        speed, x, y = 0.0, np.array([state.x_m]), np.array([state.y_m])
        yaw = np.array([state.yaw_rad + rate * dt_s])
    wrapped = (float(yaw[0]) + math.pi) % (2.0 * math.pi) - math.pi
    return replace(
        state,
        x_m=float(x[0]),
        y_m=float(y[0]),
        yaw_rad=wrapped,
        speed_mps=speed,
        turn_rate_radps=rate,
        arc_remaining_s=state.arc_remaining_s - dt_s,
    )


def route_step(
    state: FreeAgentState,
    route: Sequence[tuple[float, float]],
    next_index: int,
    speed_mps: float,
    dt_s: float,
) -> tuple[FreeAgentState, int]:
    """A scripted free agent ([[free_agents]] route) over dt_s: straight toward its next
    waypoint at speed_mps, on to the one after when it gets there within the tick; it stops at
    the last. Returns the new state and the index of the waypoint it now heads for."""
    budget_m = speed_mps * dt_s
    x_m, y_m, yaw_rad = state.x_m, state.y_m, state.yaw_rad
    while budget_m > 0.0 and next_index < len(route):
        tx_m, ty_m = route[next_index]
        gap_m = math.hypot(tx_m - x_m, ty_m - y_m)
        if gap_m > 0.0:
            yaw_rad = math.atan2(ty_m - y_m, tx_m - x_m)
        if gap_m <= budget_m:
            x_m, y_m, budget_m, next_index = tx_m, ty_m, budget_m - gap_m, next_index + 1
        else:
            x_m += (tx_m - x_m) / gap_m * budget_m
            y_m += (ty_m - y_m) / gap_m * budget_m
            budget_m = 0.0
    speed = speed_mps if next_index < len(route) else 0.0
    moved = replace(state, x_m=x_m, y_m=y_m, yaw_rad=yaw_rad, speed_mps=speed, turn_rate_radps=0.0)
    return moved, next_index

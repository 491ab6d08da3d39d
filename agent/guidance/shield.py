"""The last check before the wheels: a ground robot never drives toward a wall it is close to.

Guidance (pure pursuit on a path planned in the inflated map) and the avoider (DRCA, whose
carrots lie in free cells) keep a robot well clear of obstacles as long as its commands act
when they are given. An overloaded agent's act late (64 agents in real time on 2 cores: the
sim applied duties several ticks old), and a robot yielding to a neighbour beside a block
crept into it. This shield is a discrete control-barrier rule on the forward speed: predict
where the commanded speed and turn rate take the body over `horizon_s` (points along the
unicycle's arc); if one is within `margin_m` of contact and nearer to an obstacle than the
body is now, scale the speed down (the turn rate is kept: turning in place moves no point of
a round body) to what just reaches the margin, 0 once inside it. Motion along or away from a
wall is never limited, so the robot can always leave.

Clearance is measured to what the agent knows exactly: the scenario's known boxes and the
map's edges (analytic distances), and this tick's range hits (points on unknown obstacles).
Pure: no transport, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from messages.scenario import MapSpec


@dataclass(frozen=True)
class ShieldParams:
    """margin_m: the least clearance (m, body surface to obstacle) the robot may drive into;
    it covers the estimate's position error (a few cm on the camera fixes). horizon_s: how
    far ahead the commanded speed is projected (s): the actuation delay of an overloaded
    agent (ticks of 50 ms) and the braking."""

    margin_m: float = 0.04
    horizon_s: float = 0.5


class WallShield:
    def __init__(self, world: MapSpec, body_radius_m: float, params: ShieldParams | None = None):
        self.params = params or ShieldParams()
        self.body_radius_m = body_radius_m
        self.width_m, self.height_m = world.width_m, world.height_m
        known = [(b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m) for b in world.obstacles if b.known]
        self.boxes = np.array(known, dtype=float).reshape(-1, 4)

    def clearance_m(
        self, x_m: float, y_m: float, hits_xy: Sequence[tuple[float, float]] = ()
    ) -> float:
        """Distance (m) from the body's surface at (x, y) to the nearest known obstacle, map
        edge or range hit; negative when overlapping."""
        nearest = min(x_m, y_m, self.width_m - x_m, self.height_m - y_m)
        if len(self.boxes):
            b = self.boxes
            dx = np.maximum(np.maximum(b[:, 0] - x_m, x_m - b[:, 2]), 0.0)
            dy = np.maximum(np.maximum(b[:, 1] - y_m, y_m - b[:, 3]), 0.0)
            nearest = min(nearest, float(np.sqrt(dx * dx + dy * dy).min()))
        if hits_xy:
            points = np.asarray(hits_xy, dtype=float)
            nearest = min(nearest, float(np.hypot(points[:, 0] - x_m, points[:, 1] - y_m).min()))
        return nearest - self.body_radius_m

    def speed_mps(
        self,
        pose: tuple[float, float, float],
        speed_mps: float,
        hits_xy: Sequence[tuple[float, float]] = (),
        turn_rate_radps: float = 0.0,
    ) -> float:
        """The forward speed (m/s, signed) the robot may drive at now: speed_mps, or less."""
        if speed_mps == 0.0:
            return speed_mps
        x, y, yaw = pose
        now, floor = self.clearance_m(x, y, hits_xy), self.params.margin_m
        fraction = 1.0
        for k in range(1, ARC_POINTS + 1):
            t_s = self.params.horizon_s * k / ARC_POINTS
            ax, ay = _arc(x, y, yaw, speed_mps, turn_rate_radps, t_s)
            ahead = self.clearance_m(ax, ay, hits_xy)
            if ahead < floor and ahead < now:  # nearer, and past the margin
                fraction = min(fraction, max(0.0, (now - floor) / (now - ahead)))
        return speed_mps * fraction


ARC_POINTS = 3  # points checked along the horizon's arc


def _arc(
    x: float, y: float, yaw: float, speed_mps: float, turn_rate_radps: float, t_s: float
) -> tuple[float, float]:
    """Where a unicycle at (x, y, yaw) driving (speed, turn rate) is after t_s (exact)."""
    if abs(turn_rate_radps) < 1e-9:
        return x + speed_mps * t_s * math.cos(yaw), y + speed_mps * t_s * math.sin(yaw)
    radius = speed_mps / turn_rate_radps
    end = yaw + turn_rate_radps * t_s
    dx, dy = math.sin(end) - math.sin(yaw), math.cos(yaw) - math.cos(end)
    return x + radius * dx, y + radius * dy

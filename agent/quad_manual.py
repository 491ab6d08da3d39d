"""A quadrotor driven by hand (mode "driven", `swarm drive`): the operator's setpoint
(agent/pipeline/manual.py) as the cascade's velocity setpoint.

forward_mps is along the yaw setpoint (the heading frame: a horizontal velocity of
forward x (cos yaw, sin yaw)), yaw_rate_radps turns that yaw setpoint, climb_mps is the
vertical velocity. The position setpoint is where the vehicle is, so that the velocity it flies
is the one asked (a lead of t s would add the position gain x t to it: 24 % with the
follower's 0.2 s at 1.2 /s). A velocity that would take it into a building, below
the floor margin or above the ceiling within KEEP_OFF_S loses that part (the horizontal, or
the vertical) and the vehicle stops short: from the ground it climbs through the floor
margin before it may go sideways, and it is landed with `swarm land`, not by hand. When the
dead-man holds it (no setpoint for its deadman_s) it hovers where it was then. On the ground
it stays down, motors off, until a climb is asked: then it takes off. Frames: world ENU, m,
m/s, rad. Pure: no transport.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent.pipeline.manual import ManualSetpoint

KEEP_OFF_S = 1.0  # look this far ahead along the velocity for a building or the floor (s)


@dataclass(frozen=True)
class QuadManualOutput:
    """position_m, velocity_mps: the cascade's setpoint (world ENU); yaw_rad: its yaw;
    airborne: the motors run (False: on the ground, nothing asked to climb)."""

    position_m: tuple[float, float, float]
    velocity_mps: tuple[float, float, float]
    yaw_rad: float
    airborne: bool


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


class QuadManual:
    """The hover point of the dead-man (None while driven) and the yaw setpoint."""

    def __init__(self) -> None:
        self.hold_m: tuple[float, float, float] | None = None

    def step(
        self,
        setpoint: ManualSetpoint,
        here_m: np.ndarray,
        yaw_rad: float,
        airborne: bool,
        dt_s: float,
        is_free: Callable[[np.ndarray], bool],
    ) -> QuadManualOutput:
        """This tick's setpoint from the operator's, at the estimated position here_m, with
        the yaw setpoint yaw_rad; is_free: the 3D map's test (False in a building, under
        the floor margin, off the map)."""
        here = tuple(float(v) for v in here_m)
        if not airborne and (setpoint.held or setpoint.climb_mps <= 0.0):
            self.hold_m = None
            return QuadManualOutput((here[0], here[1], here[2]), (0.0, 0.0, 0.0), yaw_rad, False)
        if setpoint.held:
            if self.hold_m is None:
                self.hold_m = (here[0], here[1], here[2])
            return QuadManualOutput(self.hold_m, (0.0, 0.0, 0.0), yaw_rad, True)
        self.hold_m = None
        yaw = _wrap(yaw_rad + setpoint.yaw_rate_radps * dt_s)
        forward = setpoint.forward_mps
        feed = np.array([forward * math.cos(yaw), forward * math.sin(yaw), setpoint.climb_mps])
        horizontal, vertical = feed * (1.0, 1.0, 0.0), feed * (0.0, 0.0, 1.0)
        if forward and not is_free(here_m + horizontal * KEEP_OFF_S):
            feed[:2] = 0.0  # a building or the map's edge ahead: stop short, keep the height
        climb = setpoint.climb_mps
        # down into the floor margin or onto a roof, or up from free space into the ceiling:
        # hold the height (a vehicle below the floor margin may always climb out of it)
        if climb and not is_free(here_m + vertical * KEEP_OFF_S):
            if climb < 0 or is_free(here_m):
                feed[2] = 0.0
        return QuadManualOutput(
            (here[0], here[1], here[2]),
            (float(feed[0]), float(feed[1]), float(feed[2])),
            yaw,
            True,
        )

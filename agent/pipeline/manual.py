"""Manual stage (mode "driven", `swarm drive`): the operator's newest ManualControl, clipped
to the vehicle's limits, and the dead-man that holds the vehicle when none has come.

The dead-man counts on the vehicle's own clock (the sim time its ticks carry), from the tick
at which the newest setpoint was first seen: no operator clock is trusted. A setpoint older
than its own `deadman_s` is a hold (zero speed), and so is none at all: a vehicle told to
drive stands still until the first key comes. Pure: no transport, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from messages.operator import ManualControl


@dataclass(frozen=True)
class ManualLimits:
    """What the vehicle may be asked by hand: |forward| (m/s), |yaw rate| (rad/s), |climb|
    (m/s; 0 for a ground robot, which cannot climb)."""

    forward_mps: float
    yaw_rate_radps: float
    climb_mps: float = 0.0


@dataclass(frozen=True)
class ManualSetpoint:
    """What to drive this tick: forward speed along the heading (m/s), yaw rate (rad/s, CCW),
    climb (m/s, world z up); held: the dead-man holds it (all three are 0)."""

    forward_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    climb_mps: float = 0.0
    held: bool = True


HOLD = ManualSetpoint()


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class ManualDrive:
    """The newest setpoint and when (sim s) it was first seen."""

    def __init__(self, limits: ManualLimits) -> None:
        self.limits = limits
        self.newest: ManualControl | None = None
        self.pending: ManualControl | None = None  # arrived since the last tick
        self.heard_s: float | None = None
        self.last = HOLD

    def start(self) -> None:
        """A new drive begins: forget every earlier setpoint (it holds until a new one)."""
        self.newest = self.pending = self.heard_s = None
        self.last = HOLD

    def receive(self, message: ManualControl) -> None:
        """A setpoint arrived (the callback's part: keep the newest)."""
        self.pending = message

    def step(self, now_s: float) -> ManualSetpoint:
        """This tick's setpoint at sim time now_s (s)."""
        if self.pending is not None:
            self.newest, self.heard_s, self.pending = self.pending, now_s, None
        newest, heard_s = self.newest, self.heard_s
        if newest is None or heard_s is None or now_s - heard_s > newest.deadman_s:
            self.last = HOLD
        else:
            limits = self.limits
            self.last = ManualSetpoint(
                forward_mps=_clip(newest.forward_mps, limits.forward_mps),
                yaw_rate_radps=_clip(newest.yaw_rate_radps, limits.yaw_rate_radps),
                climb_mps=_clip(newest.climb_mps, limits.climb_mps),
                held=False,
            )
        return self.last


FENCE_LOOKAHEAD_S = 0.5  # by hand, the forward speed stops this far ahead of a fenced cell


def fenced_speed_mps(
    is_free: Callable[[float, float], bool], pose: tuple[float, float, float], speed_mps: float
) -> float:
    """The forward speed (m/s, signed) a driven vehicle may keep: 0 when the point it would
    reach in FENCE_LOOKAHEAD_S is in no free cell of its planning map (where keep-out zones,
    the outside of the keep-in and the boxes are inflated obstacles) while it is free now. A
    vehicle that is not free now (kidnapped into a margin) may drive, so that it can get out."""
    x_m, y_m, yaw_rad = pose
    if speed_mps == 0.0 or not is_free(x_m, y_m):
        return speed_mps
    reach_m = speed_mps * FENCE_LOOKAHEAD_S
    ahead = (x_m + reach_m * math.cos(yaw_rad), y_m + reach_m * math.sin(yaw_rad))
    return speed_mps if is_free(*ahead) else 0.0

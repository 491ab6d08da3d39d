"""Avoid stage: the seam where collision avoidance between vehicles changes the tracker's
command before control. An identity for now: the command passes through unchanged.

Frames: world frame x/y in metres, yaw in radians CCW from +x; velocities in m/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agent.guidance.pure_pursuit import GuidanceOutput


@dataclass(frozen=True)
class AvoidInput:
    """pose: estimated (x_m, y_m, yaw_rad). velocity_xy_mps: estimated world-frame velocity,
    speed * (cos yaw, sin yaw). command: the track stage's output (None: stand still).
    neighbours: what is known of the other vehicles (none yet). now_s: the time, s."""

    pose: tuple[float, float, float]
    velocity_xy_mps: tuple[float, float]
    command: GuidanceOutput | None
    neighbours: tuple[Any, ...]
    now_s: float


@dataclass(frozen=True)
class AvoidOutput:
    """command: what control is to drive (None: stand still). active: avoidance changed it."""

    command: GuidanceOutput | None
    active: bool = False


def avoid(inp: AvoidInput) -> AvoidOutput:
    """The command to drive, clear of the neighbours: for now the track stage's, unchanged."""
    return AvoidOutput(command=inp.command)

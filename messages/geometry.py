"""Small geometry helpers shared by every process (pure)."""

from __future__ import annotations

import math


def wrap_angle(angle_rad: float) -> float:
    """An angle in radians wrapped to [-pi, pi)."""
    wrapped = (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
    return -math.pi if wrapped >= math.pi else wrapped

"""The data of collision avoidance and the contract every avoider keeps.

Frames and units: every vector is in the world frame (x, y[, z], metres; ENU, z up in 3D) and
has length D = 2 or 3; velocities in m/s, times in seconds of simulation (or vehicle) time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

FreeCheck = Callable[[np.ndarray], bool]


@dataclass(frozen=True)
class Neighbour:
    """Last known state of another vehicle.

    position_m, velocity_mps: (D,) world frame, true at stamp_s (sim time, s).
    priority: higher priority yields less (any int; only the order matters).
    body_radius_m: radius of its body disc or sphere, m (> 0).
    carrot_m: its carrot (where it heads), (D,) world frame, or None when unknown.
    stuck: it reports no progress (see `Drca`); it is then given way to.
    parked: it holds its position on purpose (arrived, landed) and will not avoid; it is given
        way to like a stuck one.
    """

    vehicle_id: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    stamp_s: float
    priority: int = 0
    body_radius_m: float = 0.09
    carrot_m: np.ndarray | None = None
    stuck: bool = False
    parked: bool = False


@dataclass(frozen=True)
class OwnVehicle:
    """This vehicle now: position_m, velocity_mps (D,) world frame; priority as in Neighbour."""

    vehicle_id: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    priority: int = 0
    body_radius_m: float = 0.09


@dataclass(frozen=True)
class AvoidanceParams:
    """Tuning of the avoider; every bound is checked in __post_init__.

    horizon_s: conflicts are looked for this far ahead, s (> 0). A conflict is a closest point
        of approach within the horizon closer than r_i + r_j + separation_margin_m.
    separation_margin_m: added to the sum of the body radii, m (>= 0).
    stale_after_s: a neighbour state older than this is extrapolated at constant velocity from
        its stamp to now, s (>= 0).
    drop_after_s: a neighbour state older than this is ignored, s (>= stale_after_s).
    max_speed_mps: the vehicle's speed limit; the returned speed is in [0, max], m/s (> 0).
    max_lateral_offset_m: the moved carrot stays within this distance of the input carrot, m
        (>= 0); in 3D the offset is in the plane normal to the path (sideways and vertical).
    lateral_steps: number of offsets tried on each side of the path (>= 1).
    speed_steps: number of speeds tried below the preferred one, down to 0 (>= 1).
    allow_vertical: in 3D, also try vertical offsets (ignored in 2D).
    free_samples: points sampled on the segment vehicle -> candidate carrot and given to
        is_free, the candidate itself included (>= 1).
    safety_horizon_s: a candidate that would come within r_i + r_j + separation_margin_m / 2
        of a neighbour within this time if that
        neighbour kept its velocity (no share counted on it) is used only when every
        candidate would, s (in (0, horizon_s]).
    stuck_after_s: a vehicle that advances less than stuck_progress_m toward its carrot over
        this long reports stuck, s (> 0).
    stuck_progress_m: see stuck_after_s, m (> 0).
    side_bias: extra cost, per unit of normalised offset, of a left (not right) offset: the
        right-hand rule (>= 0).
    hysteresis: cost, per unit of normalised offset, of moving the offset from the last step's
        (>= 0); keeps the vehicle on the side it chose.
    """

    horizon_s: float = 3.0
    separation_margin_m: float = 0.03
    stale_after_s: float = 0.2
    drop_after_s: float = 1.5
    max_speed_mps: float = 0.35
    max_lateral_offset_m: float = 0.3
    lateral_steps: int = 4
    speed_steps: int = 4
    allow_vertical: bool = True
    free_samples: int = 4
    safety_horizon_s: float = 0.5
    stuck_after_s: float = 4.0
    stuck_progress_m: float = 0.05
    side_bias: float = 1.0
    hysteresis: float = 0.2

    def __post_init__(self) -> None:
        checks = {
            "horizon_s": self.horizon_s > 0,
            "separation_margin_m": self.separation_margin_m >= 0,
            "stale_after_s": self.stale_after_s >= 0,
            "drop_after_s": self.drop_after_s >= self.stale_after_s,
            "max_speed_mps": self.max_speed_mps > 0,
            "max_lateral_offset_m": self.max_lateral_offset_m >= 0,
            "lateral_steps": self.lateral_steps >= 1,
            "speed_steps": self.speed_steps >= 1,
            "free_samples": self.free_samples >= 1,
            "safety_horizon_s": 0 < self.safety_horizon_s <= self.horizon_s,
            "stuck_after_s": self.stuck_after_s > 0,
            "stuck_progress_m": self.stuck_progress_m > 0,
            "side_bias": self.side_bias >= 0,
            "hysteresis": self.hysteresis >= 0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"AvoidanceParams out of bounds: {', '.join(bad)}")


@dataclass(frozen=True)
class AvoidanceResult:
    """One avoidance decision.

    carrot_m: the moved carrot, (D,) world frame (the input carrot when nothing was changed).
    speed_mps: speed to drive towards that carrot, m/s, in [0, max_speed_mps].
    conflicts: ids of the neighbours in conflict with the preferred motion now.
    active: True when the carrot or the speed differs from the input.
    stuck: this vehicle has advanced less than stuck_progress_m over stuck_after_s.
    """

    carrot_m: np.ndarray
    speed_mps: float
    conflicts: tuple[int, ...]
    active: bool
    stuck: bool


class Avoider(Protocol):
    """A collision avoider of one vehicle, called once per control step.

    Contract (tests/agent/test_avoidance_contract.py runs it over every implementation):
    - returns a carrot of the input's shape, finite, within max_lateral_offset_m of the input
      carrot, and a speed in [0, min(preferred, max_speed_mps)];
    - with no neighbour (or only dropped ones) returns the input carrot and
      min(preferred, max) speed, active False, no conflicts;
    - never returns a moved carrot for which is_free (when given) is False;
    - deterministic: the same calls in the same order give the same results.
    """

    params: AvoidanceParams  # its tuning; the caller may narrow horizon_s between steps

    def step(
        self,
        own: OwnVehicle,
        carrot_m: np.ndarray,
        preferred_speed_mps: float,
        neighbours: Sequence[Neighbour],
        now_s: float,
        is_free: FreeCheck | None = None,
    ) -> AvoidanceResult: ...


class NoAvoidance:
    """Pass-through: the carrot and the (clipped) preferred speed, whatever the neighbours."""

    def __init__(self, params: AvoidanceParams | None = None) -> None:
        self.params = params or AvoidanceParams()

    def step(
        self,
        own: OwnVehicle,
        carrot_m: np.ndarray,
        preferred_speed_mps: float,
        neighbours: Sequence[Neighbour],
        now_s: float,
        is_free: FreeCheck | None = None,
    ) -> AvoidanceResult:
        speed = float(np.clip(preferred_speed_mps, 0.0, self.params.max_speed_mps))
        return AvoidanceResult(np.asarray(carrot_m, float).copy(), speed, (), False, False)

"""The scenario's moving targets and the vehicles' detection sensors (issue 12, paper II.C.3).

`[[free_agents]]`: targets that drive through the map in random arcs (sim/targets/free_agent.py
FreeAgentParams: the same names, units and defaults). Unlike `[[targets]]`, nobody knows where
they are until a vehicle's detection sensor sees one; from then on the overhead camera reports
it too.

`[detection]`: every vehicle's detection sensor (sim/targets/detection.py): `[detection.ground]`
a ground robot's forward sector, `[detection.quadrotor]` a quadrotor's downward cone.

Imported by messages/scenario.py (which must not be imported from here: no cycle).
"""

from __future__ import annotations

import math
from typing import Annotated

import msgspec

# Upper bounds keep TOML's inf and nan out (nan fails every comparison, inf the upper bound).
Speed = Annotated[float, msgspec.Meta(gt=0, le=100.0)]  # m/s: far above any ground target
Rate = Annotated[float, msgspec.Meta(gt=0, le=100.0)]  # rad/s, m/s^2
Duration = Annotated[float, msgspec.Meta(gt=0, le=1e6)]  # s
Distance = Annotated[float, msgspec.Meta(gt=0, le=1e6)]  # m
Noise = Annotated[float, msgspec.Meta(ge=0, le=1e3)]  # m, std per axis
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]
Coordinate = Annotated[float, msgspec.Meta(ge=-1e6, le=1e6)]  # m, world frame
FREE_AGENT_ID_PATTERN = r"^[A-Za-z0-9_.-]{1,32}$"  # the same as TargetSpec's ids


class FreeAgentSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One free agent: it appears at appear_at_s (sim time) at (x_m, y_m) heading yaw_rad
    (world frame, counter-clockwise from +x) and drives in random arcs from then on.

    Its speed is drawn per arc in [min_speed_mps, max_speed_mps] and changes by at most
    max_accel_mps2; its turn rate is at most max_turn_rate_radps (arcs use at most
    arc_turn_rate_radps, the rest is for steering clear); an arc lasts arc_mean_s on average
    (exponential). It keeps clearance_m from boxes and the map's edge by looking lookahead_s
    ahead, and never comes closer than clearance_m / 2 (the start must keep that too:
    messages/validate.py).

    route: instead of random arcs, waypoints [x_m, y_m] (world m) driven in straight legs
    from the start at max_speed_mps, in order; it stops at the last. A scripted intruder, for
    a test or a drill: every waypoint and every leg keeps clearance_m / 2 from the boxes and
    the map's edge (messages/validate.py).
    """

    id: Annotated[str, msgspec.Meta(pattern=FREE_AGENT_ID_PATTERN)]
    x_m: Coordinate
    y_m: Coordinate
    yaw_rad: Annotated[float, msgspec.Meta(ge=-2 * math.pi, le=2 * math.pi)] = 0.0
    appear_at_s: Annotated[float, msgspec.Meta(ge=0, le=1e6)] = 0.0
    min_speed_mps: Speed = 0.2
    max_speed_mps: Speed = 1.0
    max_turn_rate_radps: Rate = 0.8
    arc_turn_rate_radps: Annotated[float, msgspec.Meta(ge=0, le=100.0)] = 0.25
    max_accel_mps2: Rate = 0.5
    arc_mean_s: Duration = 3.0
    clearance_m: Distance = 0.4
    lookahead_s: Duration = 1.5
    route: Annotated[tuple[tuple[Coordinate, Coordinate], ...], msgspec.Meta(max_length=1000)] = ()

    def __post_init__(self) -> None:
        if self.min_speed_mps > self.max_speed_mps:
            raise ValueError(
                f"free agent {self.id}: min_speed_mps ({self.min_speed_mps:g}) must not exceed "
                f"max_speed_mps ({self.max_speed_mps:g})"
            )
        if self.arc_turn_rate_radps > self.max_turn_rate_radps:
            raise ValueError(
                f"free agent {self.id}: arc_turn_rate_radps ({self.arc_turn_rate_radps:g}) must "
                f"not exceed max_turn_rate_radps ({self.max_turn_rate_radps:g})"
            )


class GroundDetectionSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[detection.ground]`: a ground robot's forward sector, range_m deep and fov_deg wide
    (full angle, centred on its heading), line of sight blocked by every box. A target in it is
    reported with probability detection_prob, its position with Gaussian noise noise_std_m per
    axis, and its id when report_ids (else anonymous)."""

    range_m: Distance = 5.0
    fov_deg: Annotated[float, msgspec.Meta(gt=0, le=360)] = 90.0
    noise_std_m: Noise = 0.05
    detection_prob: Probability = 1.0
    report_ids: bool = True


class DownwardDetectionSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[detection.quadrotor]`: a quadrotor's downward cone of half-angle half_angle_deg: it
    sees the ground within altitude x tan(half angle) of the point below it (boxes do not
    occlude it). Noise, probability and ids as for the ground sensor."""

    half_angle_deg: Annotated[float, msgspec.Meta(gt=0, lt=90)] = 30.0
    noise_std_m: Noise = 0.05
    detection_prob: Probability = 1.0
    report_ids: bool = True


class DetectionSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[detection]`: the vehicles' detection sensors, by kind of vehicle."""

    ground: GroundDetectionSpec = GroundDetectionSpec()
    quadrotor: DownwardDetectionSpec = DownwardDetectionSpec()

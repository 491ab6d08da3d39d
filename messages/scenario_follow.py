"""The scenario's `[follow]` section: how a vehicle trails a free agent (issue 12, paper
II.C.3, eq. 3-8) and how long central keeps a follower on a target nobody sees.

The names, units and defaults are those of agent/guidance/follow.py FollowParams (eq. 3-4)
and agent/guidance/potential_field.py FieldParams (eq. 5-7): the paper's gains (k_Hd = 1,
k_Hphi = R2D / 5, k_obst = 100). The paper's wheel speeds are in its robots' own units; on
this project's small robots (0.45 m/s wheels, 0.15 m axle) k_Hphi = R2D / 5 m/s per rad
saturates the turn at 0.04 rad of heading error, so a scenario for them sets smaller gains
(the follow test: tests/sim/test_follow_batch.py).

Imported by messages/scenario.py (which must not be imported from here: no cycle).
"""

from __future__ import annotations

import math
from typing import Annotated

import msgspec

Gain = Annotated[float, msgspec.Meta(ge=0, le=1e6)]
Distance = Annotated[float, msgspec.Meta(gt=0, le=1e3)]  # m
Duration = Annotated[float, msgspec.Meta(gt=0, le=1e4)]  # s


class FollowSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[follow]`.

    d_trail_m: the trailing distance d_trail (m). k_hd_per_s: k_Hd of eq. 3 (1/s).
    k_hphi_mps_per_rad: k_Hphi of eq. 4 (m/s of wheel-speed difference per rad).
    allow_reverse: eq. 3 may ask for a negative speed (too close): drive back, else wait.
    d0_m, gamma, beta, k_obst, min_distance_m, min_alpha_rad: the potential field (eq. 5-7,
        agent/guidance/potential_field.py: vicinity, shape, gain and the singularities' guards).
    accel_psd_m2ps3: the target filter's white-acceleration density q (m^2/s^3), agent and
        central alike (agent/estimation/cv_filter.py).
    coast_s: an agent drives on its filter's prediction for at most this long after its last
        fix of the target, then stands still (s).
    release_after_s: central releases a follower once nobody has seen its target for this long
        (sim s; the tracker calls a track lost after 3 s already).
    """

    d_trail_m: Distance = 1.0
    k_hd_per_s: Gain = 1.0
    k_hphi_mps_per_rad: Gain = 180.0 / math.pi / 5.0
    allow_reverse: bool = True
    d0_m: Distance = 1.0
    gamma: Gain = 1.0
    beta: Annotated[float, msgspec.Meta(gt=0, le=10)] = 2.0
    k_obst: Gain = 100.0
    min_distance_m: Distance = 0.01
    min_alpha_rad: Annotated[float, msgspec.Meta(gt=0, le=math.pi)] = 0.1
    accel_psd_m2ps3: Annotated[float, msgspec.Meta(gt=0, le=1e3)] = 0.5
    coast_s: Duration = 2.0
    release_after_s: Duration = 10.0

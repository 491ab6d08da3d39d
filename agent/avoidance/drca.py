"""DRCA: distributed reactive collision avoidance applied to the pure-pursuit carrot.

Paper section IV.B; the scheme of Lalish and Morgansen, "Distributed reactive collision
avoidance", Autonomous Robots 32(3), 2012 (and E. Lalish's thesis, U. Washington, 2009).

What we follow from that formulation:
- Conflict detection by the collision cone: neighbour j is in conflict with vehicle i when,
  both keeping their velocities, their closest point of approach within the horizon is closer
  than R_ij = r_i + r_j + separation_margin_m; equivalently the first contact time
  t_c = min{t >= 0 : |d + w t| <= R_ij} (d = p_j - p_i, w = v_j - v_i) is <= horizon_s.
- Resolution by speed changes and lateral (in 3D also vertical) manoeuvres, computed on each
  vehicle from the others' broadcast states only, each vehicle doing its part on the
  assumption that the other does its own (no negotiation).
- A fixed turning convention so that symmetric encounters resolve: everyone passes on the
  right (rules of the air and of the sea). In 3D, for vertical manoeuvres, our addition: a
  semicircular rule (as for cruising levels), a track towards +x prefers to climb, the
  opposite one to descend.

Where we differ:
- Applied to the carrot, not to the vehicle (paper IV.B): the carrot is a virtual point with
  no dynamics, so the resolution is kinematic (a moved carrot and a speed) and the vehicle's
  turn-rate and acceleration limits are left to pure pursuit and the controller. Lalish and
  Morgansen's continuous-time control law and its proof of guaranteed avoidance under
  bounded turn rate therefore do not carry over; safety here is checked by simulation
  (tests/agent/test_avoidance_sim.py) with an independent distance oracle.
- Resolution is a search over a finite set of candidates: the carrot offset normal to the
  path by up to max_lateral_offset_m (2 * lateral_steps + 1 offsets in 2D; rings of 8
  directions in 3D), and slid back along the path by 0, 1/2, 4/5 or all of its distance (so
  that the vehicle may turn up to 90 degrees, e.g. round a roundabout), times speeds from the
  preferred one down to 0. The cost of a candidate velocity u (path direction t):
  (u_pref - u.t) / v_max + 1/2 (u_pref - |u|) / v_max (lost progress, and lost speed: moving
  sideways beats stopping), plus side_bias for a left offset (the right-hand rule), plus
  hysteresis for moving off the last offset; candidates in conflict cost more than any free
  one, and among them the later first contact is preferred.
- A safety layer of ours above that: a candidate that would come closer to a neighbour than
  r_i + r_j + margin / 2 within safety_horizon_s if that neighbour kept its velocity is used
  only when all would, the latest touch first, and among those already that close the one
  that closes in the slowest. It is what keeps discs apart in a crowd, where the shares that
  each vehicle counts on from the others cannot all be given.
- The share of each vehicle is written as in reciprocal velocity obstacles (van den Berg et
  al. 2008): a candidate u of vehicle i is tested against j with i's apparent velocity
  v_i + (u - v_i) / alpha_ij, alpha_ij being i's share of the change: 1/2 for equal priority,
  3/4 for the lower and 1/4 for the higher priority, 1 towards a stuck or parked neighbour.
- Deadlocks: a vehicle that advances less than stuck_progress_m towards its carrot over
  stuck_after_s reports stuck (at the first step at or after that), and drops its hysteresis.
  A stuck neighbour is given way to in full (alpha = 1). Two stuck vehicles: the one of lower
  priority, then of higher id, gives way in full, the other takes share 1/4.
- Neighbour.carrot_m is accepted but not used yet: the velocity the neighbour broadcasts
  already follows its own moved carrot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from agent.avoidance.geometry import first_contact, path_frame
from agent.avoidance.types import (
    AvoidanceParams,
    AvoidanceResult,
    FreeCheck,
    Neighbour,
    OwnVehicle,
)

SHARE_EQUAL = 0.5
SHARE_LOWER_PRIORITY = 0.75
SHARE_HIGHER_PRIORITY = 0.25
# A candidate in conflict costs at least this, more than any conflict-free one can.
_CONFLICT_COST = 10.0
_RING_DIRECTIONS_3D = 8
# Fractions of the carrot's distance by which it may slide back along the path.
_SLIDES = (0.0, 0.5, 0.8, 1.0)
# Weight of lost speed beside lost progress: a sideways move at speed costs less than a stop.
SPEED_LOSS_WEIGHT = 0.5


@dataclass(frozen=True)
class _Visible:
    """Neighbours kept after the age filter, as arrays (M rows)."""

    ids: np.ndarray
    position_m: np.ndarray
    velocity_mps: np.ndarray
    separation_m: np.ndarray
    share: np.ndarray


class Drca:
    """The avoider of one vehicle: stateful (side hysteresis and progress memory)."""

    def __init__(self, params: AvoidanceParams | None = None) -> None:
        self.params = params or AvoidanceParams()
        self._offset = np.zeros(0)  # last offset, in path-frame coefficients (metres)
        self._last_position: np.ndarray | None = None
        self._last_direction: np.ndarray | None = None
        self._progress_m = 0.0
        self._anchor = (0.0, 0.0)  # (time s, progress m) of the last real progress
        self._started = False
        self.stuck = False
        self._moves: dict[int, np.ndarray] = {}  # candidate carrot moves per dimension

    def step(
        self,
        own: OwnVehicle,
        carrot_m: np.ndarray,
        preferred_speed_mps: float,
        neighbours: Sequence[Neighbour],
        now_s: float,
        is_free: FreeCheck | None = None,
    ) -> AvoidanceResult:
        p = self.params
        position = np.asarray(own.position_m, float)
        carrot = np.asarray(carrot_m, float)
        preferred = float(np.clip(preferred_speed_mps, 0.0, p.max_speed_mps))
        self.stuck = self._track_progress(position, carrot, preferred, now_s)
        visible = self._visible(own, neighbours, now_s)
        if len(visible.ids) == 0 or preferred == 0.0:
            self._offset = np.zeros(0)
            return AvoidanceResult(carrot.copy(), preferred, (), False, self.stuck)
        to_carrot = carrot - position
        heading = _unit(to_carrot)
        just_preferred = np.array([preferred]), heading[None, :]
        preferred_contact = self._first_contact(own, position, *just_preferred, visible)[0][0, 0]
        conflicts = tuple(int(i) for i in visible.ids[preferred_contact <= p.horizon_s])
        touch_s, _ = self._first_contact(own, position, *just_preferred, visible, reciprocal=False)
        if not conflicts and touch_s.min() > p.safety_horizon_s:
            self._offset = np.zeros(0)
            return AvoidanceResult(carrot.copy(), preferred, conflicts, False, self.stuck)
        offsets = self._offsets(len(position))  # (K, D): slide back, then lateral; row 0 zero
        carrots = (
            carrot + np.outer(offsets[:, 0], to_carrot) + offsets[:, 1:] @ path_frame(to_carrot)
        )
        speeds = preferred * np.linspace(1.0, 0.0, p.speed_steps + 1)  # (S,); 0 is preferred
        directions = _unit(carrots - position)  # (K, D)
        velocities = speeds[:, None, None] * directions[None, :, :]  # (S, K, D)
        contact_s, _ = self._min_contact(own, position, speeds, directions, visible, True)
        cost = self._cost(velocities, heading, offsets[:, 1:], contact_s, preferred)
        touch_s, closing = self._min_contact(own, position, speeds, directions, visible, False)
        cost += self._safety_cost(touch_s, closing)
        return self._choose(position, carrot, carrots, speeds, offsets, cost, conflicts, is_free)

    def _track_progress(
        self, position: np.ndarray, carrot: np.ndarray, preferred: float, now_s: float
    ) -> bool:
        """Progress memory: advance along the direction to the carrot, summed step by step.

        Stuck when the advance since the anchor stays below stuck_progress_m for
        stuck_after_s; a vehicle asked to hold (preferred speed 0) is never stuck.
        """
        p = self.params
        if self._last_position is not None and self._last_direction is not None:
            self._progress_m += float((position - self._last_position) @ self._last_direction)
        self._last_position = position.copy()
        self._last_direction = _unit(carrot - position)
        if not self._started or preferred == 0.0:
            self._started = True
            self._anchor = (now_s, self._progress_m)
        if self._progress_m - self._anchor[1] >= p.stuck_progress_m:
            self._anchor = (now_s, self._progress_m)
        return now_s - self._anchor[0] >= p.stuck_after_s

    def _visible(self, own: OwnVehicle, neighbours: Sequence[Neighbour], now_s: float) -> _Visible:
        """Drop states older than drop_after_s; extrapolate those older than stale_after_s."""
        p = self.params
        kept = [n for n in neighbours if now_s - n.stamp_s <= p.drop_after_s]
        dim = len(own.position_m)
        if not kept:
            empty = np.zeros((0, dim))
            return _Visible(np.zeros(0, int), empty, empty, np.zeros(0), np.zeros(0))
        ages = np.array([now_s - n.stamp_s for n in kept])
        velocity = np.array([n.velocity_mps for n in kept], float)
        position = np.array([n.position_m for n in kept], float)
        position += np.where(ages > p.stale_after_s, ages, 0.0)[:, None] * velocity
        separation = np.array([own.body_radius_m + n.body_radius_m for n in kept])
        share = np.array([self._share(own, n) for n in kept])
        ids = np.array([n.vehicle_id for n in kept], int)
        return _Visible(ids, position, velocity, separation + p.separation_margin_m, share)

    def _share(self, own: OwnVehicle, other: Neighbour) -> float:
        """alpha_ij: the fraction of the pair's change of relative velocity that i makes."""
        if other.parked or (other.stuck and not self.stuck):
            return 1.0
        if other.stuck and self.stuck:
            own_rank = (own.priority, -own.vehicle_id)
            return 1.0 if own_rank < (other.priority, -other.vehicle_id) else SHARE_HIGHER_PRIORITY
        if own.priority == other.priority:
            return SHARE_EQUAL
        return SHARE_LOWER_PRIORITY if own.priority < other.priority else SHARE_HIGHER_PRIORITY

    def _offsets(self, dim: int) -> np.ndarray:
        if dim not in self._moves:
            self._moves[dim] = self._make_offsets(dim)
        return self._moves[dim]

    def _make_offsets(self, dim: int) -> np.ndarray:
        """Candidate carrot moves (K, D), row 0 none: column 0 slides the carrot back along
        the path by that fraction of its distance (0, 1/2, 4/5, 1), the others offset it
        normal to the path (right[, up]) by up to max_lateral_offset_m. A full slide with no
        lateral offset (the carrot on the vehicle) is left out."""
        p = self.params
        radii = p.max_lateral_offset_m * np.arange(1, p.lateral_steps + 1) / p.lateral_steps
        if dim == 2:
            lateral = np.concatenate([[0.0], radii, -radii])[:, None]
        elif not p.allow_vertical:
            right = np.concatenate([[0.0], radii, -radii])
            lateral = np.column_stack([right, np.zeros_like(right)])
        else:
            angles = 2 * np.pi * np.arange(_RING_DIRECTIONS_3D) / _RING_DIRECTIONS_3D
            ring = np.column_stack([np.cos(angles), np.sin(angles)])
            lateral = np.vstack([np.zeros((1, 2)), (radii[:, None, None] * ring).reshape(-1, 2)])
        rows = [np.column_stack([np.full(len(lateral), -slide), lateral]) for slide in _SLIDES]
        moves = np.vstack(rows)
        keep = ~((moves[:, 0] <= -1.0) & (np.abs(moves[:, 1:]).sum(axis=1) == 0.0))
        return moves[keep]

    def _min_contact(
        self,
        own: OwnVehicle,
        position: np.ndarray,
        speeds: np.ndarray,
        directions: np.ndarray,
        visible: _Visible,
        reciprocal: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per candidate (S, K): the earliest first contact (s) over the neighbours that can
        be reached within the horizon (the safety horizon when not reciprocal), and the
        fastest closing-in speed (m/s); see _first_contact.

        A neighbour at distance |d| beyond separation R + w_max h, w_max = |g_j| + s_max /
        alpha_j bounding |w| (g_j as in _first_contact), cannot be touched within h by any
        candidate: it is left out, which changes no cost (contacts after h cost nothing).
        """
        p = self.params
        if reciprocal:
            inverse, reach_s, margin = 1.0 / visible.share, p.horizon_s, 0.0
        else:
            inverse, reach_s = np.ones(len(visible.share)), p.safety_horizon_s
            margin = p.separation_margin_m / 2
        own_velocity = np.asarray(own.velocity_mps, float)
        g = visible.velocity_mps - np.outer(1.0 - inverse, own_velocity)
        w_max = np.linalg.norm(g, axis=1) + float(speeds.max()) * inverse
        distance = np.linalg.norm(visible.position_m - position, axis=1)
        near = distance - (visible.separation_m - margin) <= w_max * reach_s + 1e-9
        shape = (len(speeds), len(directions))
        if not near.any():
            return np.full(shape, np.inf), np.zeros(shape)
        subset = _Visible(*(getattr(visible, f.name)[near] for f in fields(visible)))
        contact, closing = self._first_contact(
            own, position, speeds, directions, subset, reciprocal=reciprocal
        )
        return contact.min(axis=2), closing

    def _first_contact(
        self,
        own: OwnVehicle,
        position: np.ndarray,
        speeds: np.ndarray,
        directions: np.ndarray,
        visible: _Visible,
        reciprocal: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """First contact time (s) of every candidate velocity u = s e_k with every neighbour,
        (S, K, M) for S speeds and K unit directions; and, per candidate (S, K), the fastest
        closing-in speed (m/s) on a neighbour already within the separation.

        Reciprocal: i's apparent velocity is v_i + (u - v_i) / alpha_ij: it makes its share of
        the change and counts on j for the rest (reciprocal velocity obstacle with shares), at
        the separation with margin. Not reciprocal: j keeps its velocity, at r_i + r_j + half
        the margin (the other half absorbs what a step of constant velocity hides).
        The relative velocity is w = g_j - u / alpha_ij with g_j = v_j - v_i (1 - 1 / alpha_ij),
        so the terms of the contact quadratic (geometry.first_contact) need only the (K, M)
        products e_k.g_j and e_k.d_j:  w.w = g.g - 2 s (e.g) / alpha + s^2 |e|^2 / alpha^2,
        d.w = d.g - s (e.d) / alpha.
        """
        d = visible.position_m - position  # (M, D)
        if reciprocal:
            inverse = 1.0 / visible.share
            separation = visible.separation_m
        else:
            inverse = np.ones(len(visible.share))
            separation = visible.separation_m - self.params.separation_margin_m / 2
        own_velocity = np.asarray(own.velocity_mps, float)
        g = visible.velocity_mps - np.outer(1.0 - inverse, own_velocity)  # (M, D)
        s = speeds[:, None, None]
        e_g, e_d = directions @ g.T, directions @ d.T  # (K, M)
        e_e = np.einsum("kd,kd->k", directions, directions)[:, None]  # (K, 1)
        ww = np.einsum("md,md->m", g, g) - 2 * s * e_g * inverse + s * s * e_e * inverse**2
        dw = np.einsum("md,md->m", d, g) - s * e_d * inverse
        dd = np.einsum("md,md->m", d, d) - separation**2
        contact = first_contact(ww, dw, np.broadcast_to(dd, ww.shape))
        # Already within the separation: how fast it closes in, m/s (0 when opening).
        closing = np.where(
            dd <= 0, np.maximum(-dw, 0.0) / np.sqrt(np.maximum(dd + separation**2, 1e-12)), 0.0
        )
        return contact, closing.max(axis=2)

    def _cost(
        self,
        velocities: np.ndarray,
        heading: np.ndarray,
        lateral: np.ndarray,
        contact_s: np.ndarray,
        preferred: float,
    ) -> np.ndarray:
        """Cost (S, K) of the candidate velocities u (see the module docstring):

        (u_pref - u.t) / v_max  lost progress along the path direction t,
        + SPEED_LOSS_WEIGHT (u_pref - |u|) / v_max  (moving sideways beats stopping),
        + side_bias * left offset / max offset  (the right-hand rule),
        + side_bias * vertical offset against the semicircular rule / max offset (3D),
        + hysteresis * |offset - last offset| / max offset  (not while stuck),
        + a conflict cost above any of these, smaller for a later first contact.
        """
        p = self.params
        scale = max(p.max_lateral_offset_m, 1e-9)
        progress = velocities @ heading
        speed = np.linalg.norm(velocities, axis=2)
        cost = (preferred - progress + SPEED_LOSS_WEIGHT * (preferred - speed)) / p.max_speed_mps
        left = np.maximum(-lateral[:, 0], 0.0) / scale
        dim = lateral.shape[1]
        previous = self._offset if len(self._offset) == dim else np.zeros(dim)
        hysteresis = 0.0 if self.stuck else p.hysteresis
        moved = np.linalg.norm(lateral - previous, axis=1) / scale
        cost = cost + p.side_bias * left + hysteresis * moved
        if dim == 2:
            wrong_way = lateral[:, 1] * (-1.0 if _climbs(heading) else 1.0)
            cost = cost + p.side_bias * np.maximum(wrong_way, 0.0) / scale
        late = np.clip(contact_s / p.horizon_s, 0.0, 1.0)
        return cost + np.where(contact_s <= p.horizon_s, _CONFLICT_COST * (2.0 - late), 0.0)

    def _safety_cost(self, touch_s: np.ndarray, closing_mps: np.ndarray) -> np.ndarray:
        """Above every other cost: coming too close within safety_horizon_s if the neighbours
        kept their velocities; the later, the less; already too close, the faster it closes
        in (relative to twice the max speed), the more."""
        p = self.params
        late = np.clip(touch_s / p.safety_horizon_s, 0.0, 1.0)
        closing = np.clip(closing_mps / (2 * p.max_speed_mps), 0.0, 1.0)
        too_close = touch_s <= p.safety_horizon_s
        return np.where(too_close, 3 * _CONFLICT_COST * (2.0 - late + closing), 0.0)

    def _choose(
        self,
        position: np.ndarray,
        carrot: np.ndarray,
        carrots: np.ndarray,
        speeds: np.ndarray,
        offsets: np.ndarray,
        cost: np.ndarray,
        conflicts: tuple[int, ...],
        is_free: FreeCheck | None,
    ) -> AvoidanceResult:
        """The cheapest candidate whose carrot (and the segment to it) is free."""
        free_cache: dict[int, bool] = {0: True}  # the input carrot is the tracker's own
        order = np.argsort(cost, axis=None, kind="stable")
        for flat in order:
            s, k = (int(index) for index in np.unravel_index(int(flat), cost.shape))
            if k not in free_cache:
                free_cache[k] = is_free is None or self._segment_free(position, carrots[k], is_free)
            if free_cache[k]:
                self._offset = offsets[k, 1:].copy()
                speed = float(speeds[s])
                active = bool(k != 0 or s != 0)
                return AvoidanceResult(carrots[k].copy(), speed, conflicts, active, self.stuck)
        raise AssertionError("unreachable: the input carrot is always a candidate")

    def _segment_free(self, position: np.ndarray, target: np.ndarray, is_free: FreeCheck) -> bool:
        fractions = np.arange(1, self.params.free_samples + 1) / self.params.free_samples
        return all(is_free(position + f * (target - position)) for f in fractions)


def _climbs(heading: np.ndarray) -> bool:
    """Semicircular rule for vertical manoeuvres: a vehicle whose track points to +x (ties:
    to +y) prefers to climb, the opposite track to descend, so two that meet head on part
    vertically as well as sideways."""
    if abs(heading[0]) > 1e-9:
        return bool(heading[0] > 0)
    return bool(heading[1] >= 0)


def _unit(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero rows stay zero."""
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, norm, out=np.zeros_like(vectors), where=norm > 1e-12)

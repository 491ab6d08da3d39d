"""Multi-target tracker: one constant-velocity Kalman filter per target on the sightings of
all vehicles (paper section II.C.3; V_free of eq. 3 is a track's speed estimate).

Fusion: every sighting is one update of its track at its own stamp, whichever vehicle made
it; two vehicles seeing the same target are simply two updates (each with its own noise).

Out-of-order sightings (a vehicle's message arriving late): each track keeps the sightings of
its last ``reorder_window_s`` seconds with the estimate after each (checkpoints). A sighting
older than the newest is inserted at its place in time; the filter restarts from the
checkpoint just before it and replays the later sightings, so the result equals processing
them in time order. Until the first fold of the window, a sighting older than the track's
birth fix re-initialises it from that sighting and replays the rest (so a scan delivered in
reverse still equals in-order processing). A sighting older than the window is dropped and
counted (``dropped_late``). Sightings within one ``step`` are sorted by stamp first.

Association: a sighting with a target id updates the track of that id (or starts one). One
without an id (target_id None) is matched to the anonymous tracks by gating: its squared
Mahalanobis distance d^2 = y^T S^-1 y to each track predicted to its stamp must be below the
chi-square quantile of ``gate_probability`` with 2 dof (9.21 for 0.99); the sightings of one
sensor at one stamp (a sensor sees a target at most once) are matched to tracks by the
assignment of least total d^2 (scipy.optimize.linear_sum_assignment). An unmatched sighting
starts a tentative track, unless it lies within the wider birth gate of a track (chi-square
quantile of ``birth_gate_probability``, 0.9999: d^2 <= 18.4): a consistent filter gates out 1 %
of its own target's fixes, and each would otherwise seed a duplicate track; those are counted
(``suppressed``) and dropped.

Lifecycle (defaults): TENTATIVE at birth; CONFIRMED once ``confirm_hits`` (M = 3) of its
first ``confirm_window`` (N = 5) scans (calls of ``step``, its birth scan included) had a
sighting; deleted if that fails; LOST once no sighting for ``lost_after_s`` (T = 3 s) of the
time passed to ``step``: reported once with status LOST, then dropped (a sighting of the same
id later starts a new track).
"""

from __future__ import annotations

import bisect
import enum
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment
from scipy.special import chdtri  # chi2.ppf(q, k) = chdtri(k, 1 - q), without scipy.stats

from agent.estimation import cv_filter
from agent.estimation.cv_filter import FilterState

# Cost of a gated-out pair in the assignment (d^2 units; far above any gate).
_FORBIDDEN = 1e12


class TrackStatus(enum.Enum):
    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    LOST = "lost"


class SightingLike(Protocol):
    """What the tracker reads of a sighting (sim.targets.detection.Sighting has it):
    target_id (None if anonymous), x_m, y_m (world frame), stamp_s, sensor_id, noise_std_m."""

    @property
    def target_id(self) -> int | str | None: ...
    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def stamp_s(self) -> float: ...
    @property
    def sensor_id(self) -> int: ...
    @property
    def noise_std_m(self) -> float: ...


@dataclass(frozen=True)
class TrackerParams:
    """accel_psd_m2ps3: q of the CV model; init_speed_std_mps: prior velocity std at birth;
    confirm_hits M of confirm_window N scans; lost_after_s T; gate_probability (association);
    birth_gate_probability (no new track this close to one); reorder_window_s."""

    accel_psd_m2ps3: float = 0.5
    init_speed_std_mps: float = 2.0
    confirm_hits: int = 3
    confirm_window: int = 5
    lost_after_s: float = 3.0
    gate_probability: float = 0.99
    birth_gate_probability: float = 0.9999
    reorder_window_s: float = 2.0


@dataclass(frozen=True)
class TrackEstimate:
    """A track at stamp_s (its last sighting): position (m), velocity (m/s), covariance (4, 4)
    of [x, vx, y, vy]; speed_mps is V_free; nis: NIS of its last update (nan at birth)."""

    track_id: int
    target_id: int | str | None
    status: TrackStatus
    stamp_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    covariance: np.ndarray
    hits: int
    nis: float

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vx_mps, self.vy_mps)


@dataclass
class _Entry:
    stamp_s: float
    z_xy: tuple[float, float]
    noise_std_m: float
    after: FilterState | None = None
    nis: float = math.nan


@dataclass
class _Track:
    track_id: int
    target_id: int | str | None
    base: FilterState | None  # None: the first entry is the birth fix
    kf: KalmanFilter
    speed_std_mps: float
    entries: list[_Entry] = field(default_factory=list)
    status: TrackStatus = TrackStatus.TENTATIVE
    scans: int = 0
    hit_scans: int = 0
    hit_this_scan: bool = True
    hits: int = 0

    def current(self) -> FilterState:
        last = self.entries[-1].after if self.entries else self.base
        assert last is not None
        return last

    def state_at(self, stamp_s: float, q: float) -> FilterState:
        """Estimate predicted to stamp_s from the last checkpoint not after it."""
        k = bisect.bisect_right([e.stamp_s for e in self.entries], stamp_s)
        if k > 0:
            start = self.entries[k - 1].after
        elif self.base is not None:
            start = self.base
        else:  # before the birth fix: the birth estimate, not predicted backwards
            start = self.entries[0].after
        assert start is not None
        return cv_filter.predict(start, max(stamp_s, start.stamp_s), q)

    def insert(self, entry: _Entry, params: TrackerParams) -> bool:
        """Add a sighting, replaying later ones; False if older than the window."""
        if self.base is not None and entry.stamp_s < self.base.stamp_s:
            return False
        k = bisect.bisect_right([e.stamp_s for e in self.entries], entry.stamp_s)
        self.entries.insert(k, entry)
        q = params.accel_psd_m2ps3
        state = self.entries[k - 1].after if k > 0 else self.base
        for e in self.entries[k:]:
            if state is None:  # a new oldest fix before any fold: the track is born from it
                state = cv_filter.initial_state(
                    e.z_xy[0], e.z_xy[1], e.stamp_s, e.noise_std_m, self.speed_std_mps
                )
                e.nis = math.nan
            else:
                state, e.nis = cv_filter.update(self.kf, state, e.z_xy, e.noise_std_m, e.stamp_s, q)
            e.after = state
        newest = self.entries[-1].stamp_s
        while self.entries and self.entries[0].stamp_s < newest - params.reorder_window_s:
            folded = self.entries.pop(0).after
            assert folded is not None
            self.base = folded
        self.hits += 1
        self.hit_this_scan = True
        return True

    def estimate(self) -> TrackEstimate:
        s = self.current()
        nis = self.entries[-1].nis if self.entries else math.nan
        return TrackEstimate(
            track_id=self.track_id,
            target_id=self.target_id,
            status=self.status,
            stamp_s=s.stamp_s,
            x_m=float(s.x[0]),
            y_m=float(s.x[2]),
            vx_mps=float(s.x[1]),
            vy_mps=float(s.x[3]),
            covariance=s.P.copy(),
            hits=self.hits,
            nis=nis,
        )


class MultiTargetTracker:
    """Tracks of all targets; feed it every scan's sightings with step().

    Counters: dropped_late (sightings older than the reorder window), started, deleted, lost,
    suppressed (unmatched sightings inside a track's birth gate).
    """

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._gate = float(chdtri(2, 1.0 - self.params.gate_probability))
        self._birth_gate = float(chdtri(2, 1.0 - self.params.birth_gate_probability))
        self._tracks: dict[int, _Track] = {}
        self._ids = itertools.count(1)
        self.dropped_late = 0
        self.started = 0
        self.deleted = 0
        self.lost = 0
        self.suppressed = 0

    def step(self, sightings: Iterable[SightingLike], now_s: float) -> list[TrackEstimate]:
        """One scan: sightings (any order, any vehicles) up to now_s (s). Returns every track
        alive after the scan, and those lost in it (status LOST), ordered by track id."""
        for track in self._tracks.values():
            track.hit_this_scan = False
        ordered = sorted(sightings, key=lambda s: (s.stamp_s, s.sensor_id))
        with_id = [s for s in ordered if s.target_id is not None]
        anonymous = [s for s in ordered if s.target_id is None]
        for s in with_id:
            self._by_id(s)
        for _, group in itertools.groupby(anonymous, key=lambda s: (s.stamp_s, s.sensor_id)):
            self._by_gate(list(group))
        return self._lifecycle(now_s)

    def _start(self, s: SightingLike) -> None:
        track_id = next(self._ids)
        track = _Track(
            track_id, s.target_id, None, cv_filter.make_filter(), self.params.init_speed_std_mps
        )
        self._tracks[track_id] = track
        self._add(track, s)
        self.started += 1

    def _add(self, track: _Track, s: SightingLike) -> None:
        if not track.insert(_Entry(s.stamp_s, (s.x_m, s.y_m), s.noise_std_m), self.params):
            self.dropped_late += 1

    def _by_id(self, s: SightingLike) -> None:
        for track in self._tracks.values():
            if track.target_id == s.target_id and track.status is not TrackStatus.LOST:
                self._add(track, s)
                return
        self._start(s)

    def _by_gate(self, group: list[SightingLike]) -> None:
        tracks = [
            t
            for t in self._tracks.values()
            if t.target_id is None and t.status is not TrackStatus.LOST
        ]
        near = np.full((len(group), len(tracks)), np.inf)
        q = self.params.accel_psd_m2ps3
        for j, track in enumerate(tracks):
            for i, s in enumerate(group):
                predicted = track.state_at(s.stamp_s, q)
                near[i, j] = cv_filter.mahalanobis_sq(predicted, (s.x_m, s.y_m), s.noise_std_m)
        cost = np.where(near <= self._gate, near, _FORBIDDEN)
        matched = set()
        if tracks:
            for i, j in zip(*linear_sum_assignment(cost), strict=True):
                if cost[i, j] <= self._gate:
                    self._add(tracks[j], group[i])
                    matched.add(int(i))
        for i, s in enumerate(group):
            if i in matched:
                continue
            if (near[i] <= self._birth_gate).any():
                self.suppressed += 1  # an outlier of an existing track, not a new target
            else:
                self._start(s)

    def _lifecycle(self, now_s: float) -> list[TrackEstimate]:
        p = self.params
        out = []
        for track_id in sorted(self._tracks):
            track = self._tracks[track_id]
            track.scans += 1
            track.hit_scans += int(track.hit_this_scan)
            if track.status is TrackStatus.TENTATIVE:
                if track.hit_scans >= p.confirm_hits and track.scans <= p.confirm_window:
                    track.status = TrackStatus.CONFIRMED
                elif track.scans >= p.confirm_window:
                    del self._tracks[track_id]
                    self.deleted += 1
                    continue
            if now_s - track.current().stamp_s > p.lost_after_s:
                track.status = TrackStatus.LOST
                self.lost += 1
                del self._tracks[track_id]
            out.append(track.estimate())
        return out

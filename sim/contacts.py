"""Contacts between vehicles, judged from the sim's true poses (never from messages).

Every vehicle's body is a vertical cylinder: a radius (the body or rotor span) and a
half-height around its centre. Ground robots and quadrotors alike: a cylinder bounds a round
robot exactly and a quadrotor's rotor disc (a flat cylinder) better than a sphere would, and
two cylinders touch exactly when their centres are closer than the sum of the radii in the
horizontal plane *and* closer than the sum of the half-heights vertically.

A contact is an episode: it starts when two bodies first overlap, its depth is the largest
horizontal overlap (r_a + r_b - horizontal distance, metres) seen while it lasts, and it ends
when they separate. The sim checks at every physics sub-step, so a brief touch between two
ticks is not missed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def overlapping_pairs(
    positions_m: np.ndarray, radii_m: np.ndarray, half_heights_m: np.ndarray
) -> list[tuple[int, int, float]]:
    """Pairs (i, j, depth_m) with i < j whose cylinders overlap; positions (N, 3), metres.

    depth_m is the horizontal overlap r_i + r_j - |p_i - p_j|_xy (> 0).
    """
    count = len(positions_m)
    if count < 2:
        return []
    xy = positions_m[:, :2]
    horizontal = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    vertical = np.abs(positions_m[:, None, 2] - positions_m[None, :, 2])
    reach = radii_m[:, None] + radii_m[None, :]
    height = half_heights_m[:, None] + half_heights_m[None, :]
    touching = (horizontal < reach) & (vertical < height)
    rows, cols = np.nonzero(np.triu(touching, k=1))
    return [
        (int(i), int(j), float(reach[i, j] - horizontal[i, j]))
        for i, j in zip(rows, cols, strict=True)
    ]


@dataclass
class ContactEpisode:
    """One contact between vehicles a < b: from start_s (sim time) while ongoing."""

    vehicle_a: int
    vehicle_b: int
    start_s: float
    depth_m: float
    ongoing: bool = True


@dataclass
class ContactTracker:
    """Turns per-sub-step overlaps into contact episodes."""

    episodes: list[ContactEpisode] = field(default_factory=list)
    _open: dict[tuple[int, int], ContactEpisode] = field(default_factory=dict)

    def observe(
        self,
        now_s: float,
        vehicle_ids: list[int],
        positions_m: np.ndarray,
        radii_m: np.ndarray,
        half_heights_m: np.ndarray,
    ) -> list[ContactEpisode]:
        """Record the overlaps at now_s; returns the episodes that started now."""
        started: list[ContactEpisode] = []
        touching: set[tuple[int, int]] = set()
        for i, j, depth in overlapping_pairs(positions_m, radii_m, half_heights_m):
            a, b = sorted((vehicle_ids[i], vehicle_ids[j]))
            touching.add((a, b))
            episode = self._open.get((a, b))
            if episode is None:
                episode = ContactEpisode(a, b, now_s, depth)
                self._open[(a, b)] = episode
                self.episodes.append(episode)
                started.append(episode)
            else:
                episode.depth_m = max(episode.depth_m, depth)
        for pair in [p for p in self._open if p not in touching]:
            self._open.pop(pair).ongoing = False
        return started

"""k units meet at one target (paper Fig. 3): who goes, and when each arrives.

The k units with the shortest paths go. The meeting time tau is fixed by the slowest of them
(the largest of their own minimum travel times), so that every timed carrot can keep it; with
a stagger, units arrive one after the other in priority order (higher priority first, ties by
lower id), stagger_s apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Candidate:
    """One free unit's bid for the target: its path length (m) and the shortest time (s) it can
    cover that path in; priority: higher arrives first when staggered."""

    path_length_m: float
    min_travel_s: float
    priority: int = 0


@dataclass(frozen=True)
class Rendezvous:
    """The chosen units in arrival order and each one's arrival time, relative to now (s)."""

    units: tuple[int, ...]
    arrival_s: dict[int, float]

    @property
    def tau_s(self) -> float:
        """When the first unit arrives (all of them, without a stagger)."""
        return min(self.arrival_s.values())


def plan_rendezvous(
    candidates: Mapping[int, Candidate], units: int, stagger_s: float = 0.0, margin_s: float = 0.5
) -> Rendezvous | None:
    """Choose `units` of the candidates and their arrival times; None if too few can reach.

    Candidates whose path length or travel time is not finite are unreachable. The meeting time
    is the smallest tau with tau + rank * stagger_s >= min_travel_s for every chosen unit, plus
    margin_s for the command to reach them.
    """
    if units < 1 or stagger_s < 0 or margin_s < 0:
        raise ValueError("units >= 1, stagger_s >= 0 and margin_s >= 0")
    reachable = {
        unit: c
        for unit, c in candidates.items()
        if math.isfinite(c.path_length_m) and c.path_length_m >= 0 and math.isfinite(c.min_travel_s)
    }
    if len(reachable) < units:
        return None
    chosen = sorted(reachable, key=lambda u: (reachable[u].path_length_m, u))[:units]
    order = sorted(chosen, key=lambda u: (-reachable[u].priority, u))
    tau = max(reachable[u].min_travel_s - rank * stagger_s for rank, u in enumerate(order))
    tau = max(tau, 0.0) + margin_s
    return Rendezvous(tuple(order), {u: tau + rank * stagger_s for rank, u in enumerate(order)})

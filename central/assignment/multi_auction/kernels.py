"""Primitives on the route arrays shared by every phase of the improved auction.

Route u is the row routes[u, : sizes[u] + 2]: its start node, its targets at positions
1..sizes[u], its end node (see legs.leg_matrix for the node numbering). With the start and end
as nodes every leg is a plain look-up in the leg matrix M, which keeps the inner loops free of
branches. lengths[u] holds route u's length (m). All compiled by numba, cached on disk.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.routes import TIE_WEIGHT

# every metre beyond a unit's range costs this much (a route within range always wins)
RANGE_PENALTY = 1000.0


@njit(cache=True)
def route_length(M, routes, sizes, u):
    total = 0.0
    for i in range(sizes[u] + 1):
        total += M[routes[u, i], routes[u, i + 1]]
    return total


@njit(cache=True)
def excess(length, limit):
    """The range penalty of a route of this length (m) under its unit's limit (m)."""
    return RANGE_PENALTY * max(0.0, length - limit)


@njit(cache=True)
def objective_value(lengths, limits, minmax):
    """`routes.cost` plus the range penalties."""
    total, over = lengths.sum(), 0.0
    for u in range(lengths.size):
        over += excess(lengths[u], limits[u])
    return (lengths.max() + TIE_WEIGHT * total if minmax else total) + over


@njit(cache=True)
def insert_at(routes, sizes, u, p, t):
    for i in range(sizes[u] + 2, p, -1):
        routes[u, i] = routes[u, i - 1]
    routes[u, p] = t
    sizes[u] += 1


@njit(cache=True)
def segment_of(routes, u, first, count, reverse):
    """A copy of positions first..first+count-1 of route u, reversed if asked. (Loops here and
    below instead of slicing and concatenating: numba compiles them much faster.)"""
    segment = np.empty(count, np.int64)
    for s in range(count):
        segment[s] = routes[u, first + count - 1 - s] if reverse else routes[u, first + s]
    return segment


@njit(cache=True)
def cut_out(routes, sizes, u, first, count):
    """Remove positions first..first+count-1 of route u."""
    for i in range(first, sizes[u] + 2 - count):
        routes[u, i] = routes[u, i + count]
    sizes[u] -= count


@njit(cache=True)
def chain_length(M, routes, u, first, last, reverse):
    """Length of positions first..last of route u, walked backward if reverse."""
    total = 0.0
    for i in range(first, last):
        a, b = routes[u, i], routes[u, i + 1]
        total += M[b, a] if reverse else M[a, b]
    return total


@njit(cache=True)
def others_max(lengths, u, v):
    best = 0.0
    for w in range(lengths.size):
        if w != u and w != v and lengths[w] > best:
            best = lengths[w]
    return best


@njit(cache=True)
def objective_change(lengths, limits, u, v, new_u, new_v, others, minmax):
    """Objective change, range penalties included, when routes u and v get lengths new_u
    and new_v."""
    summed = new_u + new_v - lengths[u] - lengths[v]
    over = excess(new_u, limits[u]) + excess(new_v, limits[v])
    over -= excess(lengths[u], limits[u]) + excess(lengths[v], limits[v])
    if not minmax:
        return summed + over
    old_max = max(others, lengths[u], lengths[v])
    return max(others, new_u, new_v) - old_max + TIE_WEIGHT * summed + over


@njit(cache=True)
def copy_solution(routes, sizes, lengths, to_routes, to_sizes, to_lengths):
    """Copy a solution (only the used part of each route)."""
    for u in range(sizes.size):
        for i in range(sizes[u] + 2):
            to_routes[u, i] = routes[u, i]
        to_sizes[u], to_lengths[u] = sizes[u], lengths[u]

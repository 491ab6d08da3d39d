"""Construction: the sequential auction (paper IV.B).

Each round every unit bids, for every unassigned target, its cost of inserting the target at
the best place of its current route, and the lowest bid wins. For "minsum" the bid is the
insertion cost (the added length); for "minmax" it is the length of the route after
insertion, so short routes win and the longest grows slowest (ties go to the smaller insertion
cost, then to the lower unit and target index). Only the winner's bids change between rounds.
The recreate step of the metaheuristic re-runs it on the removed targets, with bids scaled by
a random factor drawn from the Generator passed in.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.multi_auction.kernels import excess, insert_at, route_length


@njit(cache=True)
def best_insertion(M, routes, sizes, u, t):
    """(added length, position) of the cheapest insertion of target t into route u."""
    best, where = np.inf, 1
    for i in range(sizes[u] + 1):
        a, b = routes[u, i], routes[u, i + 1]
        added = M[a, t] + M[t, b] - M[a, b]
        if added < best:
            best, where = added, i + 1
    return best, where


@njit(cache=True)
def noisy_bid(M, routes, sizes, u, t, noise, rng):
    """(insertion cost as bid, position); noise > 0 scales it by a factor in 1 +- noise."""
    added, where = best_insertion(M, routes, sizes, u, t)
    if noise > 0.0:
        added *= 1.0 + noise * (2.0 * rng.random() - 1.0)
    return added, where


@njit(cache=True)
def auction(M, routes, sizes, lengths, limits, pending, minmax, noise, rng, barred):
    """Assign every target with pending[t] by sequential lowest-bid rounds (in place); unit
    barred (if >= 0) does not bid."""
    units, targets = sizes.size, pending.size
    added = np.full((units, targets), np.inf)
    where = np.zeros((units, targets), dtype=np.int64)
    for u in range(units):
        for t in range(targets):
            if pending[t] and u != barred:
                added[u, t], where[u, t] = noisy_bid(M, routes, sizes, u, t, noise, rng)
    for _ in range(pending.sum()):
        win_u, win_t, best_bid, best_added = -1, -1, np.inf, np.inf
        for u in range(units):
            for t in range(targets):
                if not pending[t]:
                    continue
                bid = lengths[u] + added[u, t] if minmax else added[u, t]
                bid += excess(lengths[u] + added[u, t], limits[u]) - excess(lengths[u], limits[u])
                if bid < best_bid or (bid == best_bid and added[u, t] < best_added):
                    win_u, win_t, best_bid, best_added = u, t, bid, added[u, t]
        insert_at(routes, sizes, win_u, where[win_u, win_t], win_t)
        pending[win_t] = False
        lengths[win_u] = route_length(M, routes, sizes, win_u)
        for t in range(targets):  # only the winner's bids change
            if pending[t]:
                added[win_u, t], where[win_u, t] = noisy_bid(M, routes, sizes, win_u, t, noise, rng)

"""Reassignment of whole routes: hand the routes (maybe reversed or rotated) to the units that
drive them best, an assignment problem (Hungarian method; bottleneck by bisection for
min-max)."""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.multi_auction.kernels import (
    excess,
    objective_value,
    route_length,
    segment_of,
)


@njit(cache=True)
def hungarian(cost):
    """Column of each row in a least-total assignment of a square cost matrix (finite)."""
    n = cost.shape[0]
    row_price, col_price = np.zeros(n + 1), np.zeros(n + 1)
    owner, way = np.zeros(n + 1, np.int64), np.zeros(n + 1, np.int64)
    for i in range(1, n + 1):
        owner[0], j0 = i, 0
        slack, used = np.full(n + 1, np.inf), np.zeros(n + 1, np.bool_)
        while owner[j0] != 0:
            used[j0] = True
            i0, delta, j1 = owner[j0], np.inf, 0
            for j in range(1, n + 1):
                if not used[j]:
                    reduced = cost[i0 - 1, j - 1] - row_price[i0] - col_price[j]
                    if reduced < slack[j]:
                        slack[j], way[j] = reduced, j0
                    if slack[j] < delta:
                        delta, j1 = slack[j], j
            for j in range(n + 1):
                if used[j]:
                    row_price[owner[j]] += delta
                    col_price[j] -= delta
                else:
                    slack[j] -= delta
            j0 = j1
        while j0 != 0:
            j1 = way[j0]
            owner[j0] = owner[j1]
            j0 = j1
    column = np.zeros(n, np.int64)
    for j in range(1, n + 1):
        column[owner[j] - 1] = j - 1
    return column


@njit(cache=True)
def capped_costs(cost, cap, big):
    """cost with every entry above cap raised to big."""
    capped = cost.copy()
    for u in range(cost.shape[0]):
        for k in range(cost.shape[1]):
            if cost[u, k] > cap:
                capped[u, k] = big
    return capped


@njit(cache=True)
def best_owners(cost, minmax):
    """Route of each unit: least total for min-sum; for min-max the least bottleneck (found
    by bisection over the cost values), then the least total under it."""
    if not minmax:
        return hungarian(cost)
    big = 1.0 + cost.size * cost.max()
    values = cost.ravel().copy()
    for i in range(1, values.size):  # insertion sort: only units^2 values, rarely called
        value, j = values[i], i
        while j > 0 and values[j - 1] > value:
            values[j] = values[j - 1]
            j -= 1
        values[j] = value
    low, high = 0, values.size - 1
    while low < high:
        middle = (low + high) // 2
        capped = capped_costs(cost, values[middle], big)
        column = hungarian(capped)
        worst = 0.0
        for u in range(cost.shape[0]):
            worst = max(worst, capped[u, column[u]])
        if worst < big:
            high = middle
        else:
            low = middle + 1
    return hungarian(capped_costs(cost, values[low], big))


@njit(cache=True)
def driven(M, body, start, end):
    """(length, cut) of the best rotation of the targets body driven from start to end: the
    route body[cut:] + body[:cut], the rotations of a closed tour through its new depot."""
    n = body.size
    chain = 0.0
    for i in range(n - 1):
        chain += M[body[i], body[i + 1]]
    best, cut = M[start, body[0]] + chain + M[body[n - 1], end], 0
    closing = M[body[n - 1], body[0]]
    for r in range(1, n):
        length = M[start, body[r]] + chain - M[body[r - 1], body[r]] + closing + M[body[r - 1], end]
        if length < best:
            best, cut = length, r
    return best, cut


@njit(cache=True)
def reassign(M, routes, sizes, lengths, limits, dirty, minmax, eps):
    """Hand the routes to the units that drive them best, each maybe reversed and rotated (a
    route's first leg and return depend on its unit); True, with dirty marks, if that gains."""
    units = sizes.size
    cost, cuts = np.zeros((units, units)), np.zeros((units, units), np.int64)
    for k in range(units):
        if sizes[k] == 0:  # an empty route costs its start -> end leg (0 unless penalised)
            for u in range(units):
                cost[u, k] = M[routes[u, 0], routes[u, sizes[u] + 1]]
            continue
        body = segment_of(routes, k, 1, sizes[k], False)
        backward = segment_of(routes, k, 1, sizes[k], True)
        for u in range(units):
            start, end = routes[u, 0], routes[u, sizes[u] + 1]
            keep, keep_cut = driven(M, body, start, end)
            flip, flip_cut = driven(M, backward, start, end)
            # a cut of -1 - c marks the reversed route cut at c
            cost[u, k], cuts[u, k] = (keep, keep_cut) if keep <= flip else (flip, -1 - flip_cut)
    penalised = cost.copy()  # the owners are chosen with the range penalties
    for u in range(units):
        for k in range(units):
            penalised[u, k] += excess(cost[u, k], limits[u])
    # each route's cheapest unit bounds any hand-over: skip the assignment if none can gain
    cheapest = np.empty(units)
    for k in range(units):
        cheapest[k] = penalised[:, k].min()
    now, over = objective_value(lengths, limits, minmax), 0.0
    for u in range(units):
        over += excess(lengths[u], limits[u])
    if minmax and over == 0.0 and cheapest.max() >= lengths.max() - eps:
        return False
    if not minmax and cheapest.sum() >= now - eps:
        return False
    owner = best_owners(penalised, minmax)
    new_lengths = np.empty(units)
    for u in range(units):
        new_lengths[u] = cost[u, owner[u]]
    if objective_value(new_lengths, limits, minmax) >= now - eps:
        return False
    old_routes, old_sizes = routes.copy(), sizes.copy()
    for u in range(units):
        k, cut = owner[u], cuts[u, owner[u]]
        n = old_sizes[k]
        body = segment_of(old_routes, k, 1, n, cut < 0)
        cut = -1 - cut if cut < 0 else cut
        for s in range(n):
            routes[u, 1 + s] = body[(cut + s) % n]
        routes[u, n + 1] = old_routes[u, old_sizes[u] + 1]
        sizes[u] = n
        lengths[u] = route_length(M, routes, sizes, u)
        dirty[u] = True
    return True

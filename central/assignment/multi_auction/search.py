"""The metaheuristic: local search to a local optimum, escaped by ruin-and-recreate.

Local search runs until no move gains: the moves inside each changed route, then the moves
between pairs of routes near each other (a target's nearest targets reach across) one of which
changed, then the reassignment of whole routes.

Ruin-and-recreate (after SISR, Christiaens and Vanden Berghe 2020): strings of targets near a
seed target (for min-max, half the time one of the longest route) are removed from several
routes, or a whole route is emptied, then re-auctioned with bids scaled by a random factor,
locally improved, and kept under threshold acceptance; the best solution is returned. The
random numbers come from the numpy Generator passed in (numba draws from it directly), so the
result depends only on the input and the Generator's state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.multi_auction.construction import auction
from central.assignment.multi_auction.inter_route import merge, pair_moves
from central.assignment.multi_auction.intra_route import or_opt, two_opt
from central.assignment.multi_auction.kernels import copy_solution, objective_value, route_length
from central.assignment.multi_auction.reassign import reassign

# sizes of the neighbourhoods removed by ruin-and-recreate, as fractions of the targets
RUIN_FRACTIONS = np.array([0.1, 0.2, 0.05, 0.3, 0.15])
# bids of the re-auction are scaled by a random factor in 1 +- this: for min-sum 0.3 (on the
# Barreto set over seeds 0-2 the worst gap 1.8 % against 2.3 % with 0.2, 2.4 % with 0.1), for
# min-max 0.2 (mTSPLib min-max mean -6.98 % against -6.85 % with 0.3)
NOISE_MINSUM, NOISE_MINMAX = 0.3, 0.2
EMPTY_EVERY = 5  # every 5th ruin empties a whole route, whose unit then may not bid
# a worse solution is accepted within this fraction of the best: for min-sum 5 % (the least
# worst gap on the Barreto set over seeds 0-2 among 1, 3 and 5 %, tests/bench/bench_mdmtsp.py),
# for min-max 2 % (mTSPLib mean gap to OR-Tools 5 s -6.98 %, against -6.83 % with 1 %,
# tests/bench/bench_routing.py)
ACCEPT_MINSUM, ACCEPT_MINMAX = 0.05, 0.02


@njit(cache=True)
def adjacent_routes(routes, sizes, close):
    """adjacent[u, v]: a target or the start of route u has one of its nearest targets (rows
    of close: targets, then unit starts) in route v, or v is empty (it may be opened)."""
    units = sizes.size
    targets = close.shape[0] - units
    route_of = np.zeros(targets, np.int64)
    for u in range(units):
        for i in range(1, sizes[u] + 1):
            route_of[routes[u, i]] = u
    adjacent = np.zeros((units, units), np.bool_)
    for u in range(units):
        if sizes[u] == 0:
            adjacent[u, :] = adjacent[:, u] = True
        for i in range(sizes[u] + 1):
            node = routes[u, i] if i else targets + u
            for w in close[node]:
                adjacent[u, route_of[w]] = adjacent[route_of[w], u] = True
    return adjacent


@njit(cache=True)
def local_search(M, routes, sizes, lengths, limits, dirty, close, minmax, max_passes, eps):
    """Sweeps of improving moves until none is left or max_passes sweeps were made. A sweep
    optimises each changed (dirty) route alone, then every pair of adjacent routes one of
    which changed. dirty is consumed."""
    units = sizes.size
    for _ in range(max_passes):
        if not dirty.any():
            return
        check = dirty.copy()
        dirty[:] = False
        adjacent = adjacent_routes(routes, sizes, close)
        for u in range(units):
            if check[u]:
                while two_opt(M, routes, sizes, u, eps) or or_opt(M, routes, sizes, u, eps):
                    pass
                lengths[u] = route_length(M, routes, sizes, u)
        for u in range(units):
            for v in range(u + 1, units):
                if not adjacent[u, v] or not (check[u] or check[v] or dirty[u] or dirty[v]):
                    continue
                if pair_moves(M, routes, sizes, lengths, limits, u, v, minmax, eps):
                    dirty[u] = dirty[v] = True
        if not dirty.any() and not minmax:  # a merge lengthens a route: never gains for min-max
            merge_routes(M, routes, sizes, lengths, limits, dirty, adjacent, minmax, eps)
        if not dirty.any():
            reassign(M, routes, sizes, lengths, limits, dirty, minmax, eps)


@njit(cache=True)
def merge_routes(M, routes, sizes, lengths, limits, dirty, adjacent, minmax, eps):
    """Every improving merge of a whole route into an adjacent one (`inter_route.merge`),
    tried once a sweep finds nothing else; the routes changed are marked dirty."""
    units = sizes.size
    for u in range(units):
        for v in range(units):
            if u != v and adjacent[u, v] and sizes[u] and sizes[v]:
                if merge(M, routes, sizes, lengths, limits, u, v, minmax, eps):
                    dirty[u] = dirty[v] = True


@njit(cache=True)
def ruin(M, routes, sizes, lengths, neighbours, count, rng, minmax):
    """Remove about count targets as strings (runs of consecutive targets) from the routes
    nearest a random seed target, at most one string per route (the string removals of
    Christiaens and Vanden Berghe's SISR). For min-max half the seeds are on the longest
    route, the one that sets the objective. Returns the removed mask; lengths are updated."""
    units, targets = sizes.size, neighbours.shape[0]
    route_of, position = np.zeros(targets, np.int64), np.zeros(targets, np.int64)
    for u in range(units):
        for i in range(1, sizes[u] + 1):
            route_of[routes[u, i]], position[routes[u, i]] = u, i
    removed, hit = np.zeros(targets, np.bool_), np.zeros(units, np.bool_)
    seed, taken = int(rng.random() * targets), 0
    longest = np.argmax(lengths)
    if minmax and sizes[longest] and rng.random() < 0.5:  # focus on the longest route
        seed = routes[longest, 1 + int(rng.random() * sizes[longest])]
    string = max(1, min(10, count))
    for k in range(targets):
        w = neighbours[seed, k]
        u = route_of[w]
        if taken >= count:
            break
        if hit[u]:
            continue
        hit[u] = True
        run = 1 + int(rng.random() * min(string, sizes[u]))
        first = max(1, min(sizes[u] - run + 1, position[w] - int(rng.random() * run)))
        for i in range(first, first + run):
            removed[routes[u, i]] = True
        taken += run
    for u in range(units):
        if hit[u]:
            end, kept = routes[u, sizes[u] + 1], 1
            for i in range(1, sizes[u] + 1):
                if not removed[routes[u, i]]:
                    routes[u, kept] = routes[u, i]
                    kept += 1
            routes[u, kept], sizes[u] = end, kept - 1
            lengths[u] = route_length(M, routes, sizes, u)
    return removed


@njit(cache=True)
def empty_route(M, routes, sizes, lengths, rng):
    """Remove every target of a random non-empty route; returns (removed mask, its unit)."""
    removed = np.zeros(routes.shape[1] - 2, np.bool_)
    used = np.flatnonzero(sizes)
    u = used[int(rng.random() * used.size)]
    for i in range(1, sizes[u] + 1):
        removed[routes[u, i]] = True
    routes[u, 1], sizes[u], lengths[u] = routes[u, sizes[u] + 1], 0, 0.0
    return removed, u


@njit(cache=True)
def improve_routes(
    M, routes, sizes, lengths, limits, minmax, max_passes, rounds, neighbours, close, rng
):
    """Local search, then `rounds` of ruin-and-recreate with threshold acceptance (a worse
    solution is kept while within a threshold of the best, shrinking linearly to 0), keeping
    the best solution found (in place)."""
    targets, units = neighbours.shape[0], sizes.size
    eps = 1e-12 * (1.0 + lengths.sum())
    local_search(
        M, routes, sizes, lengths, limits, np.ones(units, np.bool_), close, minmax, max_passes, eps
    )
    best_routes, best_sizes, best_lengths = routes.copy(), sizes.copy(), lengths.copy()
    now_routes, now_sizes, now_lengths = routes.copy(), sizes.copy(), lengths.copy()
    best = now = objective_value(lengths, limits, minmax)
    for r in range(rounds if targets >= 2 else 0):
        fraction = RUIN_FRACTIONS[r % RUIN_FRACTIONS.size]
        count = min(targets, max(3, int(fraction * targets + 0.5)))
        before, barred = lengths.copy(), -1
        if units > 1 and r % EMPTY_EVERY == EMPTY_EVERY - 1:
            pending, barred = empty_route(M, routes, sizes, lengths, rng)
        else:
            pending = ruin(M, routes, sizes, lengths, neighbours, count, rng, minmax)
        auction(
            M,
            routes,
            sizes,
            lengths,
            limits,
            pending,
            minmax,
            NOISE_MINMAX if minmax else NOISE_MINSUM,
            rng,
            barred,
        )
        changed = lengths != before  # the routes that lost or won targets
        local_search(M, routes, sizes, lengths, limits, changed, close, minmax, max_passes, eps)
        value = objective_value(lengths, limits, minmax)
        if value < best - eps:
            best = value
            copy_solution(routes, sizes, lengths, best_routes, best_sizes, best_lengths)
        if value < now + (ACCEPT_MINMAX if minmax else ACCEPT_MINSUM) * best * (1.0 - r / rounds):
            now = value
            copy_solution(routes, sizes, lengths, now_routes, now_sizes, now_lengths)
        else:
            copy_solution(now_routes, now_sizes, now_lengths, routes, sizes, lengths)
    copy_solution(best_routes, best_sizes, best_lengths, routes, sizes, lengths)

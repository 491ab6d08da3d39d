"""Improved auction for more targets than units (paper IV.B), replacing the GA in real time.

Construction is a sequential auction: each round every unit bids, for every unassigned target,
its cost of inserting the target at the best place of its current route, and the lowest bid
wins. For "minsum" the bid is the insertion cost (the added length); for "minmax" it is the
length of the route after insertion, so short routes win and the longest grows slowest (ties
go to the smaller insertion cost, then to the lower unit and target index). Only the winner's
bids change between rounds.

Improvement then runs local search until no move gains: 2-opt and or-opt inside each route
(open-path aware: the end of an open path costs nothing, so reversing a tail only changes its
first leg), relocation of a chain of 1-3 targets to another route, exchange of two targets
between routes, exchange of route tails (2-opt*), moving any run of targets into an empty
route, and handing whole routes (maybe reversed or rotated) to the units that drive them best
(an assignment problem, bottleneck for min-max). A move is taken when it lowers the objective
(`routes.cost`: the total, or the longest route plus TIE_WEIGHT times the total), so for
min-max only moves that shorten the longest route, or shorten others without lengthening it,
are taken. Route pairs are tried only when near each other (a target's nearest targets reach
across), and after a change only pairs with a changed route.

Local optima are escaped by ruin-and-recreate (after SISR, Christiaens and Vanden Berghe 2020):
strings of targets near a seed target (for min-max, half the time one of the longest route)
are removed from several routes, or a whole route is emptied, then re-auctioned with bids
scaled by a random factor, locally improved, and kept under threshold acceptance; the best
solution is returned. The pseudo-random numbers come from a generator created inside with a
fixed seed, so the result depends only on the input.

Compiled by numba, cached on disk after the first call. Costs are any non-negative matrices
(asymmetric allowed); +inf (unreachable) is replaced by a penalty larger than any finite
solution, so routes avoid unreachable legs whenever they can.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.routes import OBJECTIVES, TIE_WEIGHT, Objective, Routes, RoutingProblem

# sizes of the neighbourhoods removed by ruin-and-recreate, as fractions of the targets
RUIN_FRACTIONS = np.array([0.1, 0.2, 0.05, 0.3, 0.15])
RECREATE_NOISE = 0.2  # bids of the re-auction are scaled by a random factor in 1 +- this
CLOSE_TARGETS = 10  # routes are paired for moves when a target's 10 nearest reach across
EMPTY_EVERY = 5  # every 5th ruin empties a whole route, whose unit then may not bid
ACCEPT_THRESHOLD = 0.01  # a worse solution is accepted within this fraction of the best


def finite_costs(problem: RoutingProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start, between, back) as float arrays with +inf replaced by a penalty larger than any
    finite solution; back is zeros for open paths. Raises ValueError on NaN or negatives."""
    back = problem.return_costs
    arrays = [
        np.asarray(problem.start_costs, dtype=float),
        np.asarray(problem.target_costs, dtype=float),
        np.zeros(np.shape(problem.start_costs)) if back is None else np.asarray(back, float),
    ]
    if any(np.isnan(a).any() or (a < 0).any() for a in arrays):
        raise ValueError("costs must be non-negative numbers or +inf")
    finite = [a[np.isfinite(a)] for a in arrays]
    largest = max((float(f.max()) for f in finite if f.size), default=0.0)
    penalty = (problem.targets + 2) * (largest + 1.0) * 10.0
    start, between, back_out = (np.where(np.isfinite(a), a, penalty) for a in arrays)
    return start, between, back_out


def leg_matrix(problem: RoutingProblem) -> np.ndarray:
    """Leg lengths between all nodes, shape (T + 2U)^2: targets 0..T-1, unit u's start T+u and
    its end T+U+u. start -> target is the start cost, target -> end the return cost (0 for
    open paths), a unit's start -> its own end is 0 (the empty route)."""
    start, between, back = finite_costs(problem)
    units, targets = start.shape
    legs = np.zeros((targets + 2 * units, targets + 2 * units))
    legs[:targets, :targets] = between
    legs[targets : targets + units, :targets] = start
    legs[:targets, targets + units :] = back.T
    return legs


# Kernels. Route u is the row routes[u, : sizes[u] + 2]: its start node, its targets at
# positions 1..sizes[u], its end node. With the start and end as nodes every leg is a plain
# look-up in the leg matrix M, which keeps the inner loops free of branches.


@njit(cache=True)
def _length(M, routes, sizes, u):
    total = 0.0
    for i in range(sizes[u] + 1):
        total += M[routes[u, i], routes[u, i + 1]]
    return total


@njit(cache=True)
def _objective(lengths, minmax):
    total = lengths.sum()
    return lengths.max() + TIE_WEIGHT * total if minmax else total


@njit(cache=True)
def _best_insertion(M, routes, sizes, u, t):
    """(added length, position) of the cheapest insertion of target t into route u."""
    best, where = np.inf, 1
    for i in range(sizes[u] + 1):
        a, b = routes[u, i], routes[u, i + 1]
        added = M[a, t] + M[t, b] - M[a, b]
        if added < best:
            best, where = added, i + 1
    return best, where


@njit(cache=True)
def _insert(routes, sizes, u, p, t):
    for i in range(sizes[u] + 2, p, -1):
        routes[u, i] = routes[u, i - 1]
    routes[u, p] = t
    sizes[u] += 1


@njit(cache=True)
def _segment(routes, u, first, count, reverse):
    """A copy of positions first..first+count-1 of route u, reversed if asked. (Loops here and
    below instead of slicing and concatenating: numba compiles them much faster.)"""
    segment = np.empty(count, np.int64)
    for s in range(count):
        segment[s] = routes[u, first + count - 1 - s] if reverse else routes[u, first + s]
    return segment


@njit(cache=True)
def _cut(routes, sizes, u, first, count):
    """Remove positions first..first+count-1 of route u."""
    for i in range(first, sizes[u] + 2 - count):
        routes[u, i] = routes[u, i + count]
    sizes[u] -= count


@njit(cache=True)
def _random(state):
    """Next number in [0, 1) of a xorshift64* sequence held in state (uint64[1])."""
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


@njit(cache=True)
def _bid(M, routes, sizes, u, t, noise, state):
    """(insertion cost as bid, position); noise > 0 scales it by a factor in 1 +- noise."""
    added, where = _best_insertion(M, routes, sizes, u, t)
    if noise > 0.0:
        added *= 1.0 + noise * (2.0 * _random(state) - 1.0)
    return added, where


@njit(cache=True)
def _auction(M, routes, sizes, lengths, pending, minmax, noise, state, barred):
    """Assign every target with pending[t] by sequential lowest-bid rounds (in place); unit
    barred (if >= 0) does not bid."""
    units, targets = sizes.size, pending.size
    added = np.full((units, targets), np.inf)
    where = np.zeros((units, targets), dtype=np.int64)
    for u in range(units):
        for t in range(targets):
            if pending[t] and u != barred:
                added[u, t], where[u, t] = _bid(M, routes, sizes, u, t, noise, state)
    for _ in range(pending.sum()):
        win_u, win_t, best_bid, best_added = -1, -1, np.inf, np.inf
        for u in range(units):
            for t in range(targets):
                if not pending[t]:
                    continue
                bid = lengths[u] + added[u, t] if minmax else added[u, t]
                if bid < best_bid or (bid == best_bid and added[u, t] < best_added):
                    win_u, win_t, best_bid, best_added = u, t, bid, added[u, t]
        _insert(routes, sizes, win_u, where[win_u, win_t], win_t)
        pending[win_t] = False
        lengths[win_u] = _length(M, routes, sizes, win_u)
        for t in range(targets):  # only the winner's bids change
            if pending[t]:
                added[win_u, t], where[win_u, t] = _bid(M, routes, sizes, win_u, t, noise, state)


@njit(cache=True)
def _chain(M, routes, u, first, last, reverse):
    """Length of positions first..last of route u, walked backward if reverse."""
    total = 0.0
    for i in range(first, last):
        a, b = routes[u, i], routes[u, i + 1]
        total += M[b, a] if reverse else M[a, b]
    return total


@njit(cache=True)
def _two_opt(M, routes, sizes, u, eps):
    """One improving reversal of positions i..j of route u, applied; True if found. For an
    open path the end node costs nothing, so reversing a tail only changes its first leg."""
    n = sizes[u]
    forward, backward = np.zeros(n + 1), np.zeros(n + 1)
    for k in range(2, n + 1):
        a, b = routes[u, k - 1], routes[u, k]
        forward[k], backward[k] = forward[k - 1] + M[a, b], backward[k - 1] + M[b, a]
    for i in range(1, n):
        a, x = routes[u, i - 1], routes[u, i]
        for j in range(i + 1, n + 1):
            y, b = routes[u, j], routes[u, j + 1]
            change = M[a, y] + M[x, b] - M[a, x] - M[y, b]
            change += backward[j] - backward[i] - forward[j] + forward[i]
            if change < -eps:
                for k in range((j - i + 1) // 2):
                    routes[u, i + k], routes[u, j - k] = routes[u, j - k], routes[u, i + k]
                return True
    return False


@njit(cache=True)
def _or_opt(M, routes, sizes, u, eps):
    """One improving move of a chain of 1-3 targets elsewhere in route u (maybe reversed)."""
    n = sizes[u]
    for k in range(1, min(3, n - 1) + 1):
        for i in range(1, n - k + 2):
            f, last, a, b = routes[u, i], routes[u, i + k - 1], routes[u, i - 1], routes[u, i + k]
            removed = M[a, b] - M[a, f] - M[last, b]
            forward = _chain(M, routes, u, i, i + k - 1, False)
            backward = _chain(M, routes, u, i, i + k - 1, True)
            for g in range(n + 1):  # gap g lies between positions g and g + 1
                if i - 1 <= g <= i + k - 1:
                    continue
                x, y = routes[u, g], routes[u, g + 1]
                keep = M[x, f] + M[last, y]
                flip = M[x, last] + M[f, y] + backward - forward
                if removed - M[x, y] + min(keep, flip) < -eps:
                    segment = _segment(routes, u, i, k, flip < keep)
                    _cut(routes, sizes, u, i, k)
                    at = g + 1 if g < i else g + 1 - k
                    for s in range(k):
                        _insert(routes, sizes, u, at + s, segment[s])
                    return True
    return False


@njit(cache=True)
def _others_max(lengths, u, v):
    best = 0.0
    for w in range(lengths.size):
        if w != u and w != v and lengths[w] > best:
            best = lengths[w]
    return best


@njit(cache=True)
def _change(lengths, u, v, new_u, new_v, others, minmax):
    """Objective change when routes u and v get lengths new_u and new_v."""
    summed = new_u + new_v - lengths[u] - lengths[v]
    if not minmax:
        return summed
    old_max = max(others, lengths[u], lengths[v])
    return max(others, new_u, new_v) - old_max + TIE_WEIGHT * summed


@njit(cache=True)
def _relocate(M, routes, sizes, lengths, u, v, minmax, eps):
    """One improving move of a chain of 1-3 targets from route u into route v (maybe reversed),
    applied; True if found."""
    n, others = sizes[u], _others_max(lengths, u, v)
    for k in range(1, min(3, n) + 1):
        for i in range(1, n - k + 2):
            f, last, a, b = routes[u, i], routes[u, i + k - 1], routes[u, i - 1], routes[u, i + k]
            forward = _chain(M, routes, u, i, i + k - 1, False)
            backward = _chain(M, routes, u, i, i + k - 1, True)
            new_u = lengths[u] + M[a, b] - M[a, f] - M[last, b] - forward
            for g in range(sizes[v] + 1):
                x, y = routes[v, g], routes[v, g + 1]
                keep = M[x, f] + forward + M[last, y]
                flip = M[x, last] + backward + M[f, y]
                new_v = lengths[v] - M[x, y] + min(keep, flip)
                if _change(lengths, u, v, new_u, new_v, others, minmax) < -eps:
                    segment = _segment(routes, u, i, k, flip < keep)
                    _cut(routes, sizes, u, i, k)
                    for s in range(k):
                        _insert(routes, sizes, v, g + 1 + s, segment[s])
                    lengths[u] = _length(M, routes, sizes, u)
                    lengths[v] = _length(M, routes, sizes, v)
                    return True
    return False


@njit(cache=True)
def _exchange(M, routes, sizes, lengths, u, v, minmax, eps):
    """One improving swap of a target of route u with one of route v, applied; True if found."""
    others = _others_max(lengths, u, v)
    for i in range(1, sizes[u] + 1):
        a, x, b = routes[u, i - 1], routes[u, i], routes[u, i + 1]
        out_u = lengths[u] - M[a, x] - M[x, b]
        for j in range(1, sizes[v] + 1):
            c, y, d = routes[v, j - 1], routes[v, j], routes[v, j + 1]
            new_u = out_u + M[a, y] + M[y, b]
            new_v = lengths[v] - M[c, y] - M[y, d] + M[c, x] + M[x, d]
            if _change(lengths, u, v, new_u, new_v, others, minmax) < -eps:
                routes[u, i], routes[v, j] = y, x
                lengths[u] = _length(M, routes, sizes, u)
                lengths[v] = _length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def _head_tail(M, routes, sizes, u):
    """head[i]: length from u's start through position i - 1; tail[j]: from position j to the
    last target (0 past it)."""
    n = sizes[u]
    head, tail = np.zeros(n + 2), np.zeros(n + 2)
    for i in range(2, n + 2):
        head[i] = head[i - 1] + M[routes[u, i - 2], routes[u, i - 1]]
    for j in range(n - 1, 0, -1):
        tail[j] = tail[j + 1] + M[routes[u, j], routes[u, j + 1]]
    return head, tail


@njit(cache=True)
def _joined(M, routes, sizes, u, head, i, v, tail, j):
    """Length of unit u's start and positions 1..i-1, then route v's positions j.., then u's
    end."""
    a, end = routes[u, i - 1], routes[u, sizes[u] + 1]
    if j > sizes[v]:
        return head[i] + M[a, end]
    return head[i] + M[a, routes[v, j]] + tail[j] + M[routes[v, sizes[v]], end]


@njit(cache=True)
def _swap_tails(routes, sizes, u, i, v, j):
    """Route u keeps positions 0..i-1 and takes v's targets from position j; v likewise."""
    tail_u = _segment(routes, u, i, sizes[u] + 1 - i, False)
    tail_v = _segment(routes, v, j, sizes[v] + 1 - j, False)
    end_u, end_v = routes[u, sizes[u] + 1], routes[v, sizes[v] + 1]
    for s in range(tail_v.size):
        routes[u, i + s] = tail_v[s]
    for s in range(tail_u.size):
        routes[v, j + s] = tail_u[s]
    routes[u, i + tail_v.size], routes[v, j + tail_u.size] = end_u, end_v
    sizes[u], sizes[v] = i - 1 + tail_v.size, j - 1 + tail_u.size


@njit(cache=True)
def _cross(M, routes, sizes, lengths, u, v, minmax, eps):
    """One improving exchange of the tails of routes u and v (2-opt*), applied; True if found.
    Tails may be empty or whole routes, so a route can change hands."""
    head_u, tail_u = _head_tail(M, routes, sizes, u)
    head_v, tail_v = _head_tail(M, routes, sizes, v)
    others = _others_max(lengths, u, v)
    for i in range(1, sizes[u] + 2):
        for j in range(1, sizes[v] + 2):
            if i == sizes[u] + 1 and j == sizes[v] + 1:
                continue
            new_u = _joined(M, routes, sizes, u, head_u, i, v, tail_v, j)
            new_v = _joined(M, routes, sizes, v, head_v, j, u, tail_u, i)
            if _change(lengths, u, v, new_u, new_v, others, minmax) < -eps:
                _swap_tails(routes, sizes, u, i, v, j)
                lengths[u] = _length(M, routes, sizes, u)
                lengths[v] = _length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def _pair_moves(M, routes, sizes, lengths, u, v, minmax, eps):
    """Improving moves between routes u and v until none is left; True if any was made."""
    changed = False
    while (
        _relocate(M, routes, sizes, lengths, u, v, minmax, eps)
        or _relocate(M, routes, sizes, lengths, v, u, minmax, eps)
        or _exchange(M, routes, sizes, lengths, u, v, minmax, eps)
        or _cross(M, routes, sizes, lengths, u, v, minmax, eps)
        or _open_route(M, routes, sizes, lengths, u, v, minmax, eps)
        or _open_route(M, routes, sizes, lengths, v, u, minmax, eps)
    ):
        changed = True
    return changed


@njit(cache=True)
def _hungarian(cost):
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
def _capped(cost, cap, big):
    """cost with every entry above cap raised to big."""
    capped = cost.copy()
    for u in range(cost.shape[0]):
        for k in range(cost.shape[1]):
            if cost[u, k] > cap:
                capped[u, k] = big
    return capped


@njit(cache=True)
def _best_owners(cost, minmax):
    """Route of each unit: least total for min-sum; for min-max the least bottleneck (found
    by bisection over the cost values), then the least total under it."""
    if not minmax:
        return _hungarian(cost)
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
        capped = _capped(cost, values[middle], big)
        column = _hungarian(capped)
        worst = 0.0
        for u in range(cost.shape[0]):
            worst = max(worst, capped[u, column[u]])
        if worst < big:
            high = middle
        else:
            low = middle + 1
    return _hungarian(_capped(cost, values[low], big))


@njit(cache=True)
def _driven(M, body, start, end):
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
def _reassign(M, routes, sizes, lengths, dirty, minmax, eps):
    """Hand the routes to the units that drive them best, each maybe reversed and rotated (a
    route's first leg and return depend on its unit); True, with dirty marks, if that gains."""
    units = sizes.size
    cost, cuts = np.zeros((units, units)), np.zeros((units, units), np.int64)
    for k in range(units):
        if sizes[k] == 0:
            continue
        body = _segment(routes, k, 1, sizes[k], False)
        backward = _segment(routes, k, 1, sizes[k], True)
        for u in range(units):
            start, end = routes[u, 0], routes[u, sizes[u] + 1]
            keep, keep_cut = _driven(M, body, start, end)
            flip, flip_cut = _driven(M, backward, start, end)
            # a cut of -1 - c marks the reversed route cut at c
            cost[u, k], cuts[u, k] = (keep, keep_cut) if keep <= flip else (flip, -1 - flip_cut)
    # each route's cheapest unit bounds any hand-over: skip the assignment if none can gain
    cheapest = np.empty(units)
    for k in range(units):
        cheapest[k] = cost[:, k].min()
    if minmax and cheapest.max() >= lengths.max() - eps:
        return False
    if not minmax and cheapest.sum() >= lengths.sum() - eps:
        return False
    owner = _best_owners(cost, minmax)
    new_lengths = np.empty(units)
    for u in range(units):
        new_lengths[u] = cost[u, owner[u]]
    if _objective(new_lengths, minmax) >= _objective(lengths, minmax) - eps:
        return False
    old_routes, old_sizes = routes.copy(), sizes.copy()
    for u in range(units):
        k, cut = owner[u], cuts[u, owner[u]]
        n = old_sizes[k]
        body = _segment(old_routes, k, 1, n, cut < 0)
        cut = -1 - cut if cut < 0 else cut
        for s in range(n):
            routes[u, 1 + s] = body[(cut + s) % n]
        routes[u, n + 1] = old_routes[u, old_sizes[u] + 1]
        sizes[u] = n
        lengths[u] = _length(M, routes, sizes, u)
        dirty[u] = True
    return True


@njit(cache=True)
def _open_route(M, routes, sizes, lengths, u, v, minmax, eps):
    """One improving move of any run of route u's targets into the empty route v (maybe
    reversed), applied; True if found. Opening a route one target at a time rarely pays, a
    whole run can (the relocation above moves at most 3)."""
    n, start, end = sizes[u], routes[v, 0], routes[v, 1]
    if sizes[v] or n < 2:
        return False
    others = _others_max(lengths, u, v)
    for i in range(1, n + 1):
        a = routes[u, i - 1]
        forward = backward = 0.0
        for j in range(i, n + 1):
            if j > i:
                forward += M[routes[u, j - 1], routes[u, j]]
                backward += M[routes[u, j], routes[u, j - 1]]
            f, last, b = routes[u, i], routes[u, j], routes[u, j + 1]
            new_u = lengths[u] + M[a, b] - M[a, f] - M[last, b] - forward
            keep = M[start, f] + forward + M[last, end]
            flip = M[start, last] + backward + M[f, end]
            if _change(lengths, u, v, new_u, min(keep, flip), others, minmax) < -eps:
                run = _segment(routes, u, i, j + 1 - i, flip < keep)
                _cut(routes, sizes, u, i, run.size)
                for s in range(run.size):
                    routes[v, 1 + s] = run[s]
                routes[v, run.size + 1], sizes[v] = end, run.size
                lengths[u] = _length(M, routes, sizes, u)
                lengths[v] = _length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def _adjacent(routes, sizes, close):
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
def _local_search(M, routes, sizes, lengths, dirty, close, minmax, max_passes, eps):
    """Sweeps of improving moves until none is left or max_passes sweeps were made. A sweep
    optimises each changed (dirty) route alone, then every pair of adjacent routes one of
    which changed. dirty is consumed."""
    units = sizes.size
    for _ in range(max_passes):
        if not dirty.any():
            return
        check = dirty.copy()
        dirty[:] = False
        adjacent = _adjacent(routes, sizes, close)
        for u in range(units):
            if check[u]:
                while _two_opt(M, routes, sizes, u, eps) or _or_opt(M, routes, sizes, u, eps):
                    pass
                lengths[u] = _length(M, routes, sizes, u)
        for u in range(units):
            for v in range(u + 1, units):
                if not adjacent[u, v] or not (check[u] or check[v] or dirty[u] or dirty[v]):
                    continue
                if _pair_moves(M, routes, sizes, lengths, u, v, minmax, eps):
                    dirty[u] = dirty[v] = True
        if not dirty.any():
            _reassign(M, routes, sizes, lengths, dirty, minmax, eps)


@njit(cache=True)
def _ruin(M, routes, sizes, lengths, neighbours, count, state, minmax):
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
    seed, taken = int(_random(state) * targets), 0
    longest = np.argmax(lengths)
    if minmax and sizes[longest] and _random(state) < 0.5:  # focus on the longest route
        seed = routes[longest, 1 + int(_random(state) * sizes[longest])]
    string = max(1, min(10, count))
    for k in range(targets):
        w = neighbours[seed, k]
        u = route_of[w]
        if taken >= count:
            break
        if hit[u]:
            continue
        hit[u] = True
        run = 1 + int(_random(state) * min(string, sizes[u]))
        first = max(1, min(sizes[u] - run + 1, position[w] - int(_random(state) * run)))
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
            lengths[u] = _length(M, routes, sizes, u)
    return removed


@njit(cache=True)
def _empty_route(M, routes, sizes, lengths, state):
    """Remove every target of a random non-empty route; returns (removed mask, its unit)."""
    removed = np.zeros(routes.shape[1] - 2, np.bool_)
    used = np.flatnonzero(sizes)
    u = used[int(_random(state) * used.size)]
    for i in range(1, sizes[u] + 1):
        removed[routes[u, i]] = True
    routes[u, 1], sizes[u], lengths[u] = routes[u, sizes[u] + 1], 0, 0.0
    return removed, u


@njit(cache=True)
def _copy(routes, sizes, lengths, to_routes, to_sizes, to_lengths):
    """Copy a solution (only the used part of each route)."""
    for u in range(sizes.size):
        for i in range(sizes[u] + 2):
            to_routes[u, i] = routes[u, i]
        to_sizes[u], to_lengths[u] = sizes[u], lengths[u]


@njit(cache=True)
def _improve(M, routes, sizes, lengths, minmax, max_passes, rounds, neighbours, close):
    """Local search, then `rounds` of ruin-and-recreate with threshold acceptance (a worse
    solution is kept while within a threshold of the best, shrinking linearly to 0), keeping
    the best solution found (in place)."""
    targets, units = neighbours.shape[0], sizes.size
    eps = 1e-12 * (1.0 + lengths.sum())
    state = np.array([0x9E3779B97F4A7C15], dtype=np.uint64)  # fixed: the result is repeatable
    _local_search(
        M, routes, sizes, lengths, np.ones(units, np.bool_), close, minmax, max_passes, eps
    )
    best_routes, best_sizes, best_lengths = routes.copy(), sizes.copy(), lengths.copy()
    now_routes, now_sizes, now_lengths = routes.copy(), sizes.copy(), lengths.copy()
    best = now = _objective(lengths, minmax)
    for r in range(rounds if targets >= 2 else 0):
        fraction = RUIN_FRACTIONS[r % RUIN_FRACTIONS.size]
        count = min(targets, max(3, int(fraction * targets + 0.5)))
        before, barred = lengths.copy(), -1
        if units > 1 and r % EMPTY_EVERY == EMPTY_EVERY - 1:
            pending, barred = _empty_route(M, routes, sizes, lengths, state)
        else:
            pending = _ruin(M, routes, sizes, lengths, neighbours, count, state, minmax)
        _auction(M, routes, sizes, lengths, pending, minmax, RECREATE_NOISE, state, barred)
        changed = lengths != before  # the routes that lost or won targets
        _local_search(M, routes, sizes, lengths, changed, close, minmax, max_passes, eps)
        value = _objective(lengths, minmax)
        if value < best - eps:
            best = value
            _copy(routes, sizes, lengths, best_routes, best_sizes, best_lengths)
        if value < now + ACCEPT_THRESHOLD * best * (1.0 - r / rounds):
            now = value
            _copy(routes, sizes, lengths, now_routes, now_sizes, now_lengths)
        else:
            _copy(now_routes, now_sizes, now_lengths, routes, sizes, lengths)
    _copy(best_routes, best_sizes, best_lengths, routes, sizes, lengths)


def solve_multi_auction(
    problem: RoutingProblem,
    objective: Objective,
    improve: bool = True,
    max_passes: int = 1000,
    rounds: int = 400,
) -> Routes:
    """Routes (one list of target indices per unit, in visiting order) by auction, then,
    with improve, local search (at most max_passes sweeps each time) and `rounds` rounds of
    ruin-and-recreate. Deterministic. Units may get an empty route."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}")
    units, targets = problem.units, problem.targets
    if units == 0:
        if targets:
            raise ValueError("targets but no units")
        return []
    legs = leg_matrix(problem)
    routes = np.zeros((units, targets + 2), dtype=np.int64)
    routes[:, 0] = targets + np.arange(units)
    routes[:, 1] = targets + units + np.arange(units)
    sizes = np.zeros(units, dtype=np.int64)
    lengths = np.zeros(units)
    minmax = objective == "minmax"
    everyone = np.ones(targets, dtype=np.bool_)
    _auction(legs, routes, sizes, lengths, everyone, minmax, 0.0, np.zeros(1, np.uint64), -1)
    if improve and targets:
        near = np.minimum(legs[:targets, :targets], legs[:targets, :targets].T)
        np.fill_diagonal(near, -1.0)  # each target is its own nearest neighbour
        neighbours = np.argsort(near, axis=1, kind="stable").astype(np.int64)
        from_start = np.argsort(legs[targets : targets + units, :targets], axis=1, kind="stable")
        k = max(1, min(CLOSE_TARGETS, targets - 1))
        others = neighbours[:, 1 : k + 1] if targets > 1 else neighbours
        close = np.concatenate((others, from_start[:, :k]), axis=0)
        _improve(legs, routes, sizes, lengths, minmax, max_passes, rounds, neighbours, close)
    return [routes[u, 1 : sizes[u] + 1].tolist() for u in range(units)]

"""Moves between two routes: relocation of a chain of 1-3 targets, exchange of two targets,
exchange of route tails (2-opt*), opening an empty route with any run of targets (a split).

A move is taken when it lowers the objective (`routes.cost`: the total, or the longest route
plus TIE_WEIGHT times the total), so for min-max only moves that shorten the longest route, or
shorten others without lengthening it, are taken.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.multi_auction.kernels import (
    chain_length,
    cut_out,
    insert_at,
    objective_change,
    others_max,
    route_length,
    segment_of,
)


@njit(cache=True)
def relocate(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """One improving move of a chain of 1-3 targets from route u into route v (maybe reversed),
    applied; True if found."""
    n, others = sizes[u], others_max(lengths, u, v)
    for k in range(1, min(3, n) + 1):
        for i in range(1, n - k + 2):
            f, last, a, b = routes[u, i], routes[u, i + k - 1], routes[u, i - 1], routes[u, i + k]
            forward = chain_length(M, routes, u, i, i + k - 1, False)
            backward = chain_length(M, routes, u, i, i + k - 1, True)
            new_u = lengths[u] + M[a, b] - M[a, f] - M[last, b] - forward
            for g in range(sizes[v] + 1):
                x, y = routes[v, g], routes[v, g + 1]
                keep = M[x, f] + forward + M[last, y]
                flip = M[x, last] + backward + M[f, y]
                new_v = lengths[v] - M[x, y] + min(keep, flip)
                if objective_change(lengths, limits, u, v, new_u, new_v, others, minmax) < -eps:
                    segment = segment_of(routes, u, i, k, flip < keep)
                    cut_out(routes, sizes, u, i, k)
                    for s in range(k):
                        insert_at(routes, sizes, v, g + 1 + s, segment[s])
                    lengths[u] = route_length(M, routes, sizes, u)
                    lengths[v] = route_length(M, routes, sizes, v)
                    return True
    return False


@njit(cache=True)
def exchange(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """One improving swap of a target of route u with one of route v, applied; True if found."""
    others = others_max(lengths, u, v)
    for i in range(1, sizes[u] + 1):
        a, x, b = routes[u, i - 1], routes[u, i], routes[u, i + 1]
        out_u = lengths[u] - M[a, x] - M[x, b]
        for j in range(1, sizes[v] + 1):
            c, y, d = routes[v, j - 1], routes[v, j], routes[v, j + 1]
            new_u = out_u + M[a, y] + M[y, b]
            new_v = lengths[v] - M[c, y] - M[y, d] + M[c, x] + M[x, d]
            if objective_change(lengths, limits, u, v, new_u, new_v, others, minmax) < -eps:
                routes[u, i], routes[v, j] = y, x
                lengths[u] = route_length(M, routes, sizes, u)
                lengths[v] = route_length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def head_tail(M, routes, sizes, u):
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
def joined_length(M, routes, sizes, u, head, i, v, tail, j):
    """Length of unit u's start and positions 1..i-1, then route v's positions j.., then u's
    end."""
    a, end = routes[u, i - 1], routes[u, sizes[u] + 1]
    if j > sizes[v]:
        return head[i] + M[a, end]
    return head[i] + M[a, routes[v, j]] + tail[j] + M[routes[v, sizes[v]], end]


@njit(cache=True)
def swap_tails(routes, sizes, u, i, v, j):
    """Route u keeps positions 0..i-1 and takes v's targets from position j; v likewise."""
    tail_u = segment_of(routes, u, i, sizes[u] + 1 - i, False)
    tail_v = segment_of(routes, v, j, sizes[v] + 1 - j, False)
    end_u, end_v = routes[u, sizes[u] + 1], routes[v, sizes[v] + 1]
    for s in range(tail_v.size):
        routes[u, i + s] = tail_v[s]
    for s in range(tail_u.size):
        routes[v, j + s] = tail_u[s]
    routes[u, i + tail_v.size], routes[v, j + tail_u.size] = end_u, end_v
    sizes[u], sizes[v] = i - 1 + tail_v.size, j - 1 + tail_u.size


@njit(cache=True)
def cross(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """One improving exchange of the tails of routes u and v (2-opt*), applied; True if found.
    Tails may be empty or whole routes, so a route can change hands."""
    head_u, tail_u = head_tail(M, routes, sizes, u)
    head_v, tail_v = head_tail(M, routes, sizes, v)
    others = others_max(lengths, u, v)
    for i in range(1, sizes[u] + 2):
        for j in range(1, sizes[v] + 2):
            if i == sizes[u] + 1 and j == sizes[v] + 1:
                continue
            new_u = joined_length(M, routes, sizes, u, head_u, i, v, tail_v, j)
            new_v = joined_length(M, routes, sizes, v, head_v, j, u, tail_u, i)
            if objective_change(lengths, limits, u, v, new_u, new_v, others, minmax) < -eps:
                swap_tails(routes, sizes, u, i, v, j)
                lengths[u] = route_length(M, routes, sizes, u)
                lengths[v] = route_length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def open_route(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """One improving move of any run of route u's targets into the empty route v (maybe
    reversed), applied; True if found. Opening a route one target at a time rarely pays, a
    whole run can (the relocation above moves at most 3)."""
    n, start, end = sizes[u], routes[v, 0], routes[v, 1]
    if sizes[v] or n < 2:
        return False
    others = others_max(lengths, u, v)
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
            if (
                objective_change(lengths, limits, u, v, new_u, min(keep, flip), others, minmax)
                < -eps
            ):
                run = segment_of(routes, u, i, j + 1 - i, flip < keep)
                cut_out(routes, sizes, u, i, run.size)
                for s in range(run.size):
                    routes[v, 1 + s] = run[s]
                routes[v, run.size + 1], sizes[v] = end, run.size
                lengths[u] = route_length(M, routes, sizes, u)
                lengths[v] = route_length(M, routes, sizes, v)
                return True
    return False


@njit(cache=True)
def merge(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """The best improving move of all of route u into route v, applied (u is left empty);
    True if found. u's targets go in as the cycle they form cut at any of its legs, maybe
    reversed, at any gap of v: for closed tours that is the cheapest way two tours become one
    (relocating 1-3 targets at a time must pass through worse solutions to get there)."""
    n = sizes[u]
    if n == 0 or sizes[v] == 0:  # handing a route to an empty one is `reassign`'s
        return False
    others, new_u = others_max(lengths, u, v), M[routes[u, 0], routes[u, n + 1]]
    cycle_f = cycle_b = 0.0
    for i in range(1, n + 1):
        a, b = routes[u, i], routes[u, i % n + 1]
        cycle_f, cycle_b = cycle_f + M[a, b], cycle_b + M[b, a]
    best, best_r, best_g, best_flip = -eps, 0, -1, False
    for r in range(1, n + 1):  # the path t_r .. t_n, t_1 .. t_r-1, or reversed
        first, last = routes[u, r], routes[u, (r - 2) % n + 1]
        path_f, path_b = cycle_f - M[last, first], cycle_b - M[first, last]
        for g in range(sizes[v] + 1):
            x, y = routes[v, g], routes[v, g + 1]
            keep = M[x, first] + path_f + M[last, y]
            flip = M[x, last] + path_b + M[first, y]
            new_v = lengths[v] - M[x, y] + min(keep, flip)
            change = objective_change(lengths, limits, u, v, new_u, new_v, others, minmax)
            if change < best:
                best, best_r, best_g, best_flip = change, r, g, flip < keep
    if best_g < 0:
        return False
    body = np.empty(n, np.int64)
    for s in range(n):
        body[s] = routes[u, (best_r - 1 + s) % n + 1]
    if best_flip:
        body = body[::-1].copy()
    cut_out(routes, sizes, u, 1, n)
    for s in range(n):
        insert_at(routes, sizes, v, best_g + 1 + s, body[s])
    lengths[u] = route_length(M, routes, sizes, u)
    lengths[v] = route_length(M, routes, sizes, v)
    return True


@njit(cache=True)
def pair_moves(M, routes, sizes, lengths, limits, u, v, minmax, eps):
    """Improving moves between routes u and v until none is left; True if any was made."""
    changed = False
    while (
        relocate(M, routes, sizes, lengths, limits, u, v, minmax, eps)
        or relocate(M, routes, sizes, lengths, limits, v, u, minmax, eps)
        or exchange(M, routes, sizes, lengths, limits, u, v, minmax, eps)
        or cross(M, routes, sizes, lengths, limits, u, v, minmax, eps)
        or open_route(M, routes, sizes, lengths, limits, u, v, minmax, eps)
        or open_route(M, routes, sizes, lengths, limits, v, u, minmax, eps)
    ):
        changed = True
    return changed

"""Moves inside one route: 2-opt and or-opt.

Open-path aware: the end of an open path costs nothing (its legs into the end node are 0), so
reversing a tail only changes its first leg. Each kernel applies the first improving move it
finds and says whether it found one.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from central.assignment.multi_auction.kernels import chain_length, cut_out, insert_at, segment_of


@njit(cache=True)
def two_opt(M, routes, sizes, u, eps):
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
def or_opt(M, routes, sizes, u, eps):
    """One improving move of a chain of 1-3 targets elsewhere in route u (maybe reversed)."""
    n = sizes[u]
    for k in range(1, min(3, n - 1) + 1):
        for i in range(1, n - k + 2):
            f, last, a, b = routes[u, i], routes[u, i + k - 1], routes[u, i - 1], routes[u, i + k]
            removed = M[a, b] - M[a, f] - M[last, b]
            forward = chain_length(M, routes, u, i, i + k - 1, False)
            backward = chain_length(M, routes, u, i, i + k - 1, True)
            for g in range(n + 1):  # gap g lies between positions g and g + 1
                if i - 1 <= g <= i + k - 1:
                    continue
                x, y = routes[u, g], routes[u, g + 1]
                keep = M[x, f] + M[last, y]
                flip = M[x, last] + M[f, y] + backward - forward
                if removed - M[x, y] + min(keep, flip) < -eps:
                    segment = segment_of(routes, u, i, k, flip < keep)
                    cut_out(routes, sizes, u, i, k)
                    at = g + 1 if g < i else g + 1 - k
                    for s in range(k):
                        insert_at(routes, sizes, u, at + s, segment[s])
                    return True
    return False

"""An indexed binary min-heap on numpy arrays, compiled by numba, shared by the planners.

Entries are (key, tie, node) in three parallel arrays, ordered by key and, on equal keys, by
the LARGER tie first (a search's g: ties broken toward the goal). pos[node] is the node's
slot, so that a node already in the heap is moved (decrease-key) rather than pushed again:
the heap never holds more entries than there are nodes.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def sift_up(keys: np.ndarray, tie: np.ndarray, nodes: np.ndarray, pos: np.ndarray, i: int) -> None:
    """Move entry i toward the root until its parent is not after it."""
    key, g, node = keys[i], tie[i], nodes[i]
    while i > 0:
        up = (i - 1) >> 1
        if keys[up] < key or (keys[up] == key and tie[up] >= g):
            break
        keys[i], tie[i], nodes[i] = keys[up], tie[up], nodes[up]
        pos[nodes[i]] = i
        i = up
    keys[i], tie[i], nodes[i] = key, g, node
    pos[node] = i


@njit(cache=True)
def sift_down(
    keys: np.ndarray, tie: np.ndarray, nodes: np.ndarray, pos: np.ndarray, size: int, i: int
) -> None:
    """Move entry i toward the leaves until no child comes before it."""
    key, g, node = keys[i], tie[i], nodes[i]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        right = child + 1
        if right < size and (
            keys[right] < keys[child] or (keys[right] == keys[child] and tie[right] > tie[child])
        ):
            child = right
        if key < keys[child] or (key == keys[child] and g >= tie[child]):
            break
        keys[i], tie[i], nodes[i] = keys[child], tie[child], nodes[child]
        pos[nodes[i]] = i
        i = child
    keys[i], tie[i], nodes[i] = key, g, node
    pos[node] = i


@njit(cache=True)
def pop(keys: np.ndarray, tie: np.ndarray, nodes: np.ndarray, pos: np.ndarray, size: int) -> tuple:
    """Remove the first entry; returns (its node, the new size)."""
    top = nodes[0]
    size -= 1
    if size > 0:
        keys[0], tie[0], nodes[0] = keys[size], tie[size], nodes[size]
        sift_down(keys, tie, nodes, pos, size, 0)
    return top, size

"""Closest approach and first contact of discs or spheres in constant-velocity motion.

Relative position d = p_j - p_i and relative velocity w = v_j - v_i (world frame, m and m/s).
The distance at time t is |d + w t|; contact at separation R first happens at the smallest root
of  a t^2 + 2 b t + c = 0,  a = w.w, b = d.w, c = d.d - R^2,  t = (-b - sqrt(b^2 - a c)) / a.
"""

from __future__ import annotations

import numpy as np

_TINY = 1e-12


def time_to_contact(d: np.ndarray, w: np.ndarray, separation_m: np.ndarray) -> np.ndarray:
    """First time (s, >= 0) at which |d + w t| <= separation_m, np.inf if never.

    d, w: (..., D) relative position and velocity; separation_m broadcast to d's shape[:-1].
    """
    a = np.einsum("...i,...i->...", w, w)
    b = np.einsum("...i,...i->...", d, w)
    c = np.einsum("...i,...i->...", d, d) - np.asarray(separation_m) ** 2
    return first_contact(a, b, c)


def first_contact(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Smallest t >= 0 with a t^2 + 2 b t + c <= 0 (a = w.w, b = d.w, c = d.d - R^2), inf if
    none. Already closer than R (c <= 0): 0 when approaching (b < 0), else inf, so that two
    vehicles that came too close may separate."""
    disc = b * b - a * c
    hits = (b < 0) & (disc > 0) & (a > _TINY)
    root = np.where(hits, (-b - np.sqrt(np.maximum(disc, 0.0))) / np.maximum(a, _TINY), np.inf)
    return np.where(c <= 0, np.where(b < 0, 0.0, np.inf), np.maximum(root, 0.0))


def closest_approach(d: np.ndarray, w: np.ndarray, horizon_s: float) -> tuple[float, float]:
    """Time (s, in [0, horizon]) and distance (m) of the closest point of approach."""
    a = float(w @ w)
    t = 0.0 if a < _TINY else float(np.clip(-(d @ w) / a, 0.0, horizon_s))
    return t, float(np.linalg.norm(d + w * t))


def path_frame(direction: np.ndarray) -> np.ndarray:
    """Unit right (and, in 3D, up) vectors normal to a direction, as rows (D-1, D).

    2D: right = (t_y, -t_x). 3D: right = t x z (horizontal), up = right x t; a vertical path
    takes -y as its right. The right-hand rule of `Drca` means positive along `right`.
    """
    norm = float(np.linalg.norm(direction))
    t = direction / norm if norm > _TINY else np.eye(len(direction))[0]
    if len(t) == 2:
        return np.array([[t[1], -t[0]]])
    right = np.cross(t, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:
        right = np.array([0.0, -1.0, 0.0])
    right = right / np.linalg.norm(right)
    return np.array([right, np.cross(right, t)])

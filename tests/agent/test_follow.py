"""Trailing law (eq. 3, 4) in closed loop with a unicycle, and the eq. 3 misprint.

Unicycle: speed v = K_Hd, turn rate w = 2 K_Hphi / axle (eq. 8 with no obstacle: V_R - V_L =
2 K_Hphi), clipped at |w| <= W_MAX; Euler steps of DT_S."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.guidance.follow import (
    R2D,
    FollowParams,
    follow_terms,
    trailing_speed_mps,
    trailing_speed_printed_mps,
)

AXLE_M = 0.15
W_MAX = 3.0
# The paper's k_Hphi = R2D / 5 gives w = 2 * 11.46 / 0.15 = 153 rad/s per rad; Euler is stable
# and monotone for 153 * dt < 1.
DT_S = 0.005


def _simulate(pose, target, target_velocity, params, t_end_s, stop_at_s=math.inf):
    x, y, yaw = pose
    tx, ty = target
    out = []
    for k in range(round(t_end_s / DT_S)):
        t = k * DT_S
        moving = t < stop_at_s
        vx, vy = target_velocity if moving else (0.0, 0.0)
        terms = follow_terms((x, y, yaw), (tx, ty), math.hypot(vx, vy), params)
        w = float(np.clip(2.0 * terms.k_hphi_mps / AXLE_M, -W_MAX, W_MAX))
        x += terms.k_hd_mps * math.cos(yaw) * DT_S
        y += terms.k_hd_mps * math.sin(yaw) * DT_S
        yaw += w * DT_S
        tx += vx * DT_S
        ty += vy * DT_S
        out.append((t + DT_S, terms.distance_m - params.d_trail_m, terms.heading_error_rad))
    return np.array(out)


def test_paper_gains_are_the_defaults() -> None:
    params = FollowParams()
    assert params.k_hphi_mps_per_rad == pytest.approx(180.0 / math.pi / 5.0)
    assert R2D == pytest.approx(57.29577951308232)
    assert params.k_hd_per_s == 1.0


def test_on_the_line_the_error_decays_as_exp_minus_k_t() -> None:
    # Behind the target on its line, aligned: dD/dt = V - K_Hd = -k (D - d) exactly.
    params = FollowParams(d_trail_m=1.0, k_hd_per_s=1.0)
    run = _simulate((0.0, 0.0, 0.0), (4.0, 0.0), (0.5, 0.0), params, 6.0)
    t, error = run[:, 0], run[:, 1]
    expected = 3.0 * np.exp(-params.k_hd_per_s * (t - DT_S))
    # Euler's per-step factor (1 - k dt) vs exp(-k dt): relative gap <= k^2 dt t / 2 <= 1.5 %
    # at t = 6 s, plus one step of lag in the sampling.
    assert np.all(np.abs(error - expected) <= 0.02 * 3.0 + 1e-9)


@pytest.mark.parametrize("k_hd", [0.5, 1.0, 2.0])
def test_from_the_side_it_converges_to_the_trailing_distance(k_hd: float) -> None:
    params = FollowParams(d_trail_m=1.5, k_hd_per_s=k_hd)
    run = _simulate((0.0, 3.0, -1.0), (2.0, 0.0), (0.6, 0.0), params, 30.0)
    t, error, heading = run[:, 0], run[:, 1], run[:, 2]
    late = t > 20.0
    # First-order dynamics: once aligned the error decays with time constant 1 / k; after
    # 20 s (>= 10 time constants from |error| < 3 m) 3 m * exp(-10) = 0.14 mm remain. The
    # lateral offset decays too (the line of sight swings onto the target's line), so allow
    # 1 mm; the heading loop (153 1/s) leaves the heading error under 1 mrad.
    assert np.max(np.abs(error[late])) < 1e-3
    assert np.max(np.abs(heading[late])) < 1e-3


def test_target_stops_follower_settles_at_d_trail_backing_off_if_needed() -> None:
    params = FollowParams(d_trail_m=2.0)
    # Start too close (D = 1 m) behind a target that stops at once: the sum law backs off.
    run = _simulate((0.0, 0.0, 0.0), (1.0, 0.0), (0.5, 0.0), params, 12.0, stop_at_s=0.0)
    assert abs(run[-1, 1]) < 0.01
    # Clipped at 0, the follower waits at its distance instead.
    waiting = FollowParams(d_trail_m=2.0, allow_reverse=False)
    run = _simulate((0.0, 0.0, 0.0), (1.0, 0.0), (0.5, 0.0), waiting, 12.0, stop_at_s=0.0)
    assert abs(run[-1, 1] - (1.0 - 2.0)) < 1e-9


def test_printed_second_case_jumps_at_d_trail_and_the_sum_does_not() -> None:
    v, k, d = 0.8, 1.0, 1.0
    eps = 1e-6
    gap_sum = trailing_speed_mps(d + eps, d, v, k) - trailing_speed_mps(d - eps, d, v, k)
    gap_printed = trailing_speed_printed_mps(d + eps, d, v, k) - trailing_speed_printed_mps(
        d - eps, d, v, k
    )
    assert gap_sum == pytest.approx(2 * k * eps)
    assert gap_printed == pytest.approx(v, rel=1e-4)  # the jump is V_free
    # The printed law gives 0 for a stopped target whatever the distance inside d_trail.
    assert trailing_speed_printed_mps(0.2, d, 0.0, k) == 0.0
    assert trailing_speed_mps(0.2, d, 0.0, k) == pytest.approx(-0.8)

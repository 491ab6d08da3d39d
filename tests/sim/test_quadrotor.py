"""Tests of the quadrotor model (paper eq 9-12): closed forms, signs, ground, RK4 order.

The comparison with an independent implementation (rotorpy) is in test_quadrotor_rotorpy.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.vehicles.quadrotor import (
    QuadrotorParams,
    QuadrotorState,
    body_rates_radps,
    rotation_body_to_world,
    rotor_speeds_for,
    rotor_wrench,
    step,
)

P = QuadrotorParams()
WH = P.hover_rotor_speed_radps()
ONES = np.ones(4)


def _hovering(z_m: float = 10.0, **fields: object) -> QuadrotorState:
    return replace(
        QuadrotorState(position_m=(0.0, 0.0, z_m), rotor_speeds_radps=(WH,) * 4), **fields
    )


def _fly(
    state: QuadrotorState, command: tuple[float, ...], duration_s: float, dt_s: float = 0.01
) -> QuadrotorState:
    for _ in range(round(duration_s / dt_s)):
        state = step(state, P, command, dt_s).state
    return state


def test_hover_speed_is_the_closed_form_and_holds_altitude() -> None:
    # 4 b W_h^2 = m g, written out: W_h = sqrt(0.53 * 9.81 / (4 * 3.13e-5)) = 203.784 rad/s.
    assert WH == pytest.approx(math.sqrt(0.53 * 9.81 / (4 * 3.13e-5)), rel=1e-12)
    end = _fly(_hovering(), (WH,) * 4, duration_s=5.0)
    # Thrust equals weight to rounding (~1e-15 m/s^2), so 5 s of hover moves < 1e-9 m.
    assert np.allclose(end.position_m, (0.0, 0.0, 10.0), atol=1e-9)
    assert np.allclose(end.attitude_rad, 0.0, atol=1e-12)


def test_free_fall_with_rotors_off() -> None:
    start = QuadrotorState(position_m=(1.0, 2.0, 50.0), velocity_mps=(0.5, 0.0, 1.0))
    end = _fly(start, (0.0,) * 4, duration_s=2.0)
    # z = z0 + v0 t - g t^2 / 2 is a polynomial of degree 2, which RK4 integrates exactly.
    assert end.position_m[2] == pytest.approx(50.0 + 2.0 - 0.5 * 9.81 * 4.0, abs=1e-9)
    assert end.velocity_mps[2] == pytest.approx(1.0 - 9.81 * 2.0, abs=1e-9)
    assert end.position_m[0] == pytest.approx(2.0, abs=1e-9)


def test_eq11_by_hand() -> None:
    w = np.array([100.0, 200.0, 300.0, 400.0])
    u1, u2, u3, u4 = rotor_wrench(P, w, ONES)
    b, l_m, d = 3.13e-5, 0.232, 7.5e-7
    assert u1 == pytest.approx(b * (1e4 + 4e4 + 9e4 + 16e4), rel=1e-12)
    assert u2 == pytest.approx(l_m * b * (16e4 - 4e4), rel=1e-12)
    assert u3 == pytest.approx(l_m * b * (9e4 - 1e4), rel=1e-12)
    assert u4 == pytest.approx(d * (-1e4 + 4e4 - 9e4 + 16e4), rel=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_rotor_speeds_for_inverts_eq11(seed: int) -> None:
    rng = np.random.default_rng(seed)
    speeds = rng.uniform(50.0, 300.0, 4)
    wrench = rotor_wrench(P, speeds, ONES)
    assert rotor_speeds_for(P, *wrench) == pytest.approx(speeds, rel=1e-9)
    # And the other way round, from a wrench near hover.
    weight = P.mass_kg * P.gravity_mps2
    u = (weight * rng.uniform(0.8, 1.5), *rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.02, 0.02))
    assert rotor_wrench(P, rotor_speeds_for(P, *u), ONES) == pytest.approx(u, rel=1e-9, abs=1e-12)


def test_signs_roll_pitch_yaw() -> None:
    dw = 5.0
    # More left (W4) than right (W2): positive roll, left side up, thrust tilts to -y.
    rolled = _fly(_hovering(), (WH, WH - dw, WH, WH + dw), duration_s=0.3)
    assert rolled.attitude_rad[0] > 0.01 and rolled.velocity_mps[1] < 0.0
    left_arm_world = rotation_body_to_world(*rolled.attitude_rad) @ np.array([0.0, 1.0, 0.0])
    assert left_arm_world[2] > 0.0
    # More rear (W3) than front (W1): positive pitch, nose down, accelerates +x at yaw 0 ...
    pitched = _fly(_hovering(), (WH - dw, WH, WH + dw, WH), duration_s=0.3)
    nose_world = rotation_body_to_world(*pitched.attitude_rad) @ np.array([1.0, 0.0, 0.0])
    assert pitched.attitude_rad[1] > 0.01 and nose_world[2] < 0.0
    # (U4 = -2 d dw^2 yaws it slightly, turning a little of the +x push into y.)
    assert (
        pitched.velocity_mps[0] > 0.0
        and abs(pitched.velocity_mps[1]) < 1e-3 * pitched.velocity_mps[0]
    )
    # ... and +y (north) at yaw +90 degrees.
    north = _fly(_hovering(attitude_rad=(0.0, 0.0, math.pi / 2)), (WH - dw, WH, WH + dw, WH), 0.3)
    assert north.velocity_mps[1] > 0.0 and abs(north.velocity_mps[0]) < 1e-3 * north.velocity_mps[1]
    # More W2, W4 than W1, W3: U4 > 0, yaw counter-clockwise (positive).
    yawed = _fly(_hovering(), (WH - dw, WH + dw, WH - dw, WH + dw), duration_s=0.3)
    assert yawed.attitude_rad[2] > 0.001 and abs(yawed.attitude_rad[0]) < 1e-12


def test_motor_lag_reaches_63_percent_at_tau() -> None:
    tau = P.motor_time_constant_s
    start = _hovering(rotor_speeds_radps=(150.0,) * 4)
    end = step(start, P, (250.0,) * 4, dt_s=tau).state
    # W(tau) = 250 - 100 e^-1 = 213.2 rad/s; RK4 at h = tau / 5 errs by ~(1/5)^5 / 120 ~ 3e-6.
    expected = 250.0 - 100.0 * math.exp(-1.0)
    assert end.rotor_speeds_radps == pytest.approx((expected,) * 4, abs=1e-3)
    # Commands beyond the limits are clipped: the lag heads for max_rotor_speed.
    clipped = step(start, P, (1e4,) * 4, dt_s=tau).state
    assert clipped.rotor_speeds_radps[0] == pytest.approx(300.0 - 150.0 * math.exp(-1), abs=1e-3)


def test_rests_on_the_ground_with_rotors_off_and_below_hover() -> None:
    grounded = QuadrotorState(on_ground=True, attitude_rad=(0.0, 0.0, 0.7))
    for command in ((0.0,) * 4, (0.99 * WH,) * 4):
        state = grounded
        for _ in range(200):
            result = step(state, P, command, 0.01)
            state = result.state
            assert not result.crashed and result.touchdown_speed_mps is None
        assert state.on_ground and state.position_m == (0.0, 0.0, 0.0)
        assert state.attitude_rad[2] == pytest.approx(0.7)
        # Resting level, the accelerometer reads +g up whatever the thrust.
        assert result.specific_force_body_mps2 == pytest.approx((0.0, 0.0, 9.81), abs=1e-12)


def test_hover_plus_thrust_lifts_off() -> None:
    state, lifted = QuadrotorState(on_ground=True), False
    for _ in range(100):
        result = step(state, P, (1.05 * WH,) * 4, 0.01)
        lifted |= result.lifted_off
        state = result.state
    assert lifted and not state.on_ground
    # Net acceleration at most (1.05^2 - 1) g = 1.01 m/s^2 for < 1 s: z < 0.51 m, and > 0.
    assert 0.0 < state.position_m[2] < 0.5 * (1.05**2 - 1.0) * 9.81


@pytest.mark.parametrize(("descent_mps", "crash"), [(3.0, True), (0.2, False)])
def test_touchdown_speed_and_crash(descent_mps: float, crash: bool) -> None:
    # Hover thrust: the descent speed stays constant, so the touchdown speed is the start speed.
    state = _hovering(z_m=0.5, velocity_mps=(0.0, 0.0, -descent_mps))
    results = [step(state, P, (WH,) * 4, 0.01)]
    while results[-1].touchdown_speed_mps is None and len(results) < 1000:
        results.append(step(results[-1].state, P, (WH,) * 4, 0.01))
    final = results[-1]
    assert final.touchdown_speed_mps == pytest.approx(descent_mps, abs=1e-9)
    assert final.crashed is crash and final.state.on_ground
    assert final.state.position_m[2] == 0.0
    # 0.5 m at constant speed: the touchdown comes in the tick holding t = 0.5 / v.
    assert len(results) == math.ceil(0.5 / descent_mps / 0.01 - 1e-9)


def test_falling_touchdown_speed_matches_energy() -> None:
    # Rotors off from 2 m at -1 m/s: v = sqrt(v0^2 + 2 g h) = 6.34 m/s, a crash.
    state = QuadrotorState(position_m=(0.0, 0.0, 2.0), velocity_mps=(0.0, 0.0, -1.0))
    result = step(state, P, (0.0,) * 4, 1.0)
    # The crossing is solved for constant acceleration over a sub-step: exact here.
    assert result.touchdown_speed_mps == pytest.approx(math.sqrt(1.0 + 2 * 9.81 * 2.0), abs=1e-9)
    assert result.crashed and result.state.on_ground


def test_rk4_is_fourth_order() -> None:
    # A 3-axis manoeuvre with the gyroscopic and cross-inertia terms active.
    start = _hovering(rates_radps=(0.5, -0.3, 0.2), velocity_mps=(1.0, 0.0, 0.0))
    command = (WH - 20.0, WH + 15.0, WH + 10.0, WH - 5.0)
    runs = (64, 128, 256, 8192)
    final = [step(start, P, command, 0.4, substeps=n).state.as_vector() for n in runs]
    errors = [np.max(np.abs(x - final[-1])) for x in final[:-1]]
    # Global error C h^4: halving h divides it by 2^4 = 16, up to the O(h) correction of the
    # next term; at h / tau <= 0.21 (h = 6.25 ms) that correction is below ~20 %:
    # the ratio lies in [12.8, 19.2].
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 16.0 * 0.8 < coarse / fine < 16.0 * 1.2


def test_gyroscopic_term_conserves_angular_momentum() -> None:
    # No drag torque (d = 0), W1 = W3, W2 = W4: U2 = U3 = U4 = 0 but Omega = 2 (W2 - W1) != 0.
    params = replace(P, drag_coefficient_nms2=0.0)
    w13, w24 = 180.0, 225.0
    state = _hovering(rates_radps=(0.5, 0.0, 0.0), rotor_speeds_radps=(w13, w24, w13, w24))
    inertia = np.diag([params.ixx_kgm2, params.iyy_kgm2, params.izz_kgm2])
    omega_r = -w13 + w24 - w13 + w24

    def momentum_world(s: QuadrotorState) -> np.ndarray:
        # Body plus rotors: h = J_R (W1 - W2 + W3 - W4) z_b = -J_R Omega z_b.
        rotors = np.array([0.0, 0.0, -params.rotor_inertia_kgm2 * omega_r])
        body = inertia @ np.array(body_rates_radps(s.attitude_rad, s.rates_radps))
        return rotation_body_to_world(*s.attitude_rad) @ (body + rotors)

    start = momentum_world(state)
    for _ in range(10):
        state = step(state, params, (w13, w24, w13, w24), 0.01).state
    roll = abs(state.attitude_rad[0])
    drift = np.linalg.norm(momentum_world(state) - start)
    # The rotors' momentum tilts with the body by J_R |Omega| sin(roll): the body must take it
    # up through the gyroscopic term, pitching at theta' = -J_R Omega roll / Iyy; with the
    # printed sign the momentum would drift by twice the exchange. The small-angle model's own
    # error is first order: the pitch rate it builds about the Euler axis has a body yaw part
    # r = -theta' sin(roll), worth Izz |theta'| sin(roll) = (Izz / Iyy) roll x exchange; allow
    # twice that for the second-order rest (0.18 x exchange at roll = 0.05 rad).
    exchange = params.rotor_inertia_kgm2 * abs(omega_r) * math.sin(roll)
    assert roll == pytest.approx(0.05, rel=1e-2) and exchange > 2.5e-4
    assert drift < 2.0 * (params.izz_kgm2 / params.iyy_kgm2) * roll * exchange

"""Tests of the quadrotor model (paper eq 9-12): closed forms, signs, ground, RK4 order, and a
comparison with an independent implementation (rotorpy's Multirotor, at the end).

rotorpy's install pulls pandas, gymnasium and cvxopt (~95 MB) that its Multirotor does not
need, so it is not in the dev extra: `make test` installs it with `pip install --no-deps
rotorpy` (its Multirotor needs only numpy and scipy). Run by hand without it, the rotorpy
comparisons are skipped with that reason; the rest still runs.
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


def test_steady_wind_drags_towards_the_wind_speed() -> None:
    # Level hover (thrust = weight) in a 3 m/s east wind with linear drag c: m v' = -c (v - w),
    # so v_x(t) = w (1 - e^{-c t / m}); a linear ODE RK4 follows to ~(h c / m)^4, far below 1e-6.
    params = replace(P, linear_drag_coefficient_nspm=0.2)
    state = _hovering()
    for _ in range(100):
        state = step(state, params, (WH,) * 4, 0.01, wind_mps=(3.0, 0.0, 0.0)).state
    expected = 3.0 * (1.0 - math.exp(-0.2 * 1.0 / P.mass_kg))
    assert state.velocity_mps[0] == pytest.approx(expected, abs=1e-6)
    assert state.position_m[2] == pytest.approx(10.0, abs=1e-9)


def test_dead_left_rotor_rolls_negative_with_the_closed_form_acceleration() -> None:
    # Rotor 4 (left) dead, thrust and drag torque: U2 = -l b W_h^2, U1 = 3 b W_h^2, U4 = -d W_h^2.
    start = _hovering()
    dt_s = 1e-3
    result = step(start, P, (WH,) * 4, dt_s, rotor_thrust_scale=(1.0, 1.0, 1.0, 0.0))
    roll_accel = -P.arm_length_m * P.thrust_coefficient_ns2 * WH**2 / P.ixx_kgm2
    # Constant torque over 1 ms (rotors held at W_h by the command): roll' = accel x dt.
    assert result.state.rates_radps[0] == pytest.approx(roll_accel * dt_s, rel=1e-9)
    assert result.specific_force_body_mps2[2] == pytest.approx(0.75 * 9.81, rel=1e-12)
    yaw_accel = -P.drag_coefficient_nms2 * WH**2 / P.izz_kgm2
    assert result.state.rates_radps[2] == pytest.approx(yaw_accel * dt_s, rel=1e-6)
    # Pitch only through the cross term roll' yaw' (Izz - Ixx) / Iyy: O(dt^3), ~4e-8 rad/s.
    assert abs(result.state.rates_radps[1]) < 1e-6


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


# --- Against rotorpy ------------------------------------------------------------------------
#
# rotorpy's Multirotor is a full rigid body (quaternion attitude, body rates, I w' = tau -
# w x I w) integrated by scipy's solve_ivp; we set it up with the same mass, inertia, rotor
# positions (+ configuration, arm l), thrust and drag coefficients, spin directions (its
# rotor_directions (-1, 1, -1, 1) give U4 of eq 11), motor lag tau and speed limits, its
# aerodynamics and ground off, DOP853 at rtol 1e-11. rotorpy has no rotor gyroscopic term, so
# our J_R is 0 here (the gyroscopic term is checked above by angular momentum).
#
# Integration tolerance (single-axis cases, where the Euler rates are exactly the body rates):
# the only non-polynomial input is the motor lag exp(-t / tau). RK4's relative error per
# sub-step on it is (h / tau)^5 / 120 = 1.1e-8 at h = 2 ms, tau = 30 ms; summed over the
# 250 sub-steps of 0.5 s that is <= 2.8e-6 of the rotor-speed step, twice that on the
# torques (they go as W^2) and on the angles and positions, their integrals. DOP853 at rtol
# 1e-11 adds ~1e-9. Hence each quantity must agree to REL x (its excursion) + ABS.
REL = 1e-5
ABS = 1e-9
P_NO_GYRO = replace(P, rotor_inertia_kgm2=0.0)
# A pure roll (pitch) torque step: W1 = W3 (W2 = W4) raised so that U4 = 0, rotors already at
# the command, so nothing but U2 (U3) acts and the motion stays about one axis.
W_SIDE = math.sqrt(WH**2 + 2.0**2)
PURE_ROLL = (W_SIDE, WH - 2.0, W_SIDE, WH + 2.0)
PURE_PITCH = (WH - 2.0, W_SIDE, WH + 2.0, W_SIDE)


def _rotorpy_vehicle() -> object:
    # Only these tests need rotorpy (not in the dev extra: see the module docstring).
    rotorpy_multirotor = pytest.importorskip("rotorpy.vehicles.multirotor")
    arm = P.arm_length_m
    params = {
        "mass": P.mass_kg,
        "Ixx": P.ixx_kgm2,
        "Iyy": P.iyy_kgm2,
        "Izz": P.izz_kgm2,
        "Ixy": 0.0,
        "Ixz": 0.0,
        "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {
            "r1": np.array([arm, 0.0, 0.0]),
            "r2": np.array([0.0, -arm, 0.0]),
            "r3": np.array([-arm, 0.0, 0.0]),
            "r4": np.array([0.0, arm, 0.0]),
        },
        "rotor_directions": np.array([-1, 1, -1, 1]),
        "k_eta": P.thrust_coefficient_ns2,
        "k_m": P.drag_coefficient_nms2,
        "tau_m": P.motor_time_constant_s,
        "rotor_speed_min": P.min_rotor_speed_radps,
        "rotor_speed_max": P.max_rotor_speed_radps,
    }
    integrator = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-12}
    return rotorpy_multirotor.Multirotor(
        params, aero=False, enable_ground=False, integrator_kwargs=integrator
    )


def _run_both(
    command: tuple[float, ...],
    rotors_radps: tuple[float, ...] = (WH,) * 4,
    duration_s: float = 0.5,
    dt_s: float = 0.01,
) -> dict:
    """Both models from rest at z = 10 m under one rotor command; per-tick histories."""
    from scipy.spatial.transform import Rotation

    vehicle = _rotorpy_vehicle()
    theirs = {
        "x": np.array([0.0, 0.0, 10.0]),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.array(rotors_radps),
    }
    ours = _hovering(rotor_speeds_radps=rotors_radps)
    keys = ("pos", "vel", "euler", "rates", "rotors")
    hist: dict = {f"{side}_{k}": [] for side in ("ours", "theirs") for k in keys}
    for _ in range(round(duration_s / dt_s)):
        theirs = vehicle.step(theirs, {"cmd_motor_speeds": np.array(command)}, dt_s)
        ours = step(ours, P_NO_GYRO, command, dt_s).state
        yaw, pitch, roll = Rotation.from_quat(theirs["q"]).as_euler("ZYX")
        for name, value in zip(
            keys,
            (theirs["x"], theirs["v"], (roll, pitch, yaw), theirs["w"], theirs["rotor_speeds"]),
            strict=True,
        ):
            hist[f"theirs_{name}"].append(np.array(value, dtype=float))
        for name, value in zip(
            keys,
            (
                ours.position_m,
                ours.velocity_mps,
                ours.attitude_rad,
                ours.rates_radps,
                ours.rotor_speeds_radps,
            ),
            strict=True,
        ):
            hist[f"ours_{name}"].append(np.array(value, dtype=float))
    return {k: np.array(v) for k, v in hist.items()}


def _assert_agree(hist: dict, name: str, start: np.ndarray) -> None:
    ours, theirs = hist[f"ours_{name}"], hist[f"theirs_{name}"]
    excursion = np.max(np.abs(theirs - start), axis=0)
    assert np.all(np.abs(ours - theirs) <= REL * excursion + ABS), name


@pytest.mark.parametrize(
    ("case", "command", "rotors"),
    [
        ("hover", (WH,) * 4, (WH,) * 4),
        ("roll", PURE_ROLL, PURE_ROLL),
        ("pitch", PURE_PITCH, PURE_PITCH),
        # From hover through the motor lag: W2, W4 up, W1, W3 down; U2 = U3 = 0 all along.
        ("yaw", (WH - 10.0, WH + 10.0, WH - 10.0, WH + 10.0), (WH,) * 4),
    ],
)
def test_single_axis_manoeuvres_match_rotorpy(
    case: str, command: tuple[float, ...], rotors: tuple[float, ...]
) -> None:
    hist = _run_both(command, rotors)
    start = {
        "pos": np.array([0.0, 0.0, 10.0]),
        "vel": np.zeros(3),
        "euler": np.zeros(3),
        "rates": np.zeros(3),
        "rotors": np.array(rotors),
    }
    for name, value in start.items():
        # Our rates are Euler-angle rates, rotorpy's body rates: equal for one-axis motion.
        _assert_agree(hist, name, value)
    moved = float(np.max(np.abs(hist["theirs_euler"])))
    assert (moved > 0.1) is (case != "hover")


def test_roll_and_pitch_together_match_rotorpy_within_the_small_angle_bound() -> None:
    # W = (WH - a, WH - a, WH + a, WH + a) from hover through the lag: U2 = U3, U4 = 0.
    a = 1.5
    dt_s = 0.01
    hist = _run_both((WH - a, WH - a, WH + a, WH + a), dt_s=dt_s)
    # Same torques, r = 0 in both: our (roll', pitch') are rotorpy's body rates (p, q) exactly.
    ours_rates, theirs_rates = hist["ours_rates"], hist["theirs_rates"]
    assert np.all(np.abs(ours_rates - theirs_rates) <= REL * np.max(np.abs(theirs_rates)) + ABS)
    # The angles differ by the integral of (W^-1(eta) - I) w with r = 0:
    #   roll' - p = s_phi t_theta q, pitch' - q = (c_phi - 1) q, yaw' = s_phi q / c_theta,
    # so with A the largest roll or pitch so far and Q(t) = int |q| dt:
    #   |d_roll| <= sin A tan A Q, |d_pitch| <= (1 - cos A) Q, |d_yaw| <= tan A Q.
    angles = np.maximum(np.abs(hist["ours_euler"][:, :2]), np.abs(hist["theirs_euler"][:, :2]))
    big_a = np.maximum.accumulate(np.max(angles, axis=1))
    # |q| rises monotonically here, so the right Riemann sum over ticks bounds its integral.
    q_int = np.cumsum(np.abs(theirs_rates[:, 1])) * dt_s
    bound = np.stack(
        [np.sin(big_a) * np.tan(big_a) * q_int, (1 - np.cos(big_a)) * q_int, np.tan(big_a) * q_int],
        axis=1,
    )
    euler_gap = np.abs(hist["ours_euler"] - hist["theirs_euler"])
    assert np.all(euler_gap <= bound + REL * np.max(angles) + ABS)
    # The thrust direction R e3 moves by at most |d_roll| + |d_pitch| + sqrt(2) sin A |d_yaw|
    # (yaw only turns its horizontal part, of norm <= sqrt(2) sin A), so the accelerations
    # differ by at most U1_max / m times that; integrated twice (right sums of a rising bound).
    u1_max = rotor_wrench(P, np.full(4, WH + a), ONES)[0]
    tilt_gap = bound[:, 0] + bound[:, 1] + math.sqrt(2) * np.sin(big_a) * bound[:, 2]
    vel_bound = np.cumsum(u1_max / P.mass_kg * tilt_gap) * dt_s
    pos_bound = np.cumsum(vel_bound) * dt_s
    pos_gap = np.linalg.norm(hist["ours_pos"] - hist["theirs_pos"], axis=1)
    vel_gap = np.linalg.norm(hist["ours_vel"] - hist["theirs_vel"], axis=1)
    assert np.all(pos_gap <= pos_bound + 1e-6) and np.all(vel_gap <= vel_bound + 1e-6)
    # Not vacuous: the bounds are a fraction of the motion itself.
    assert bound[-1, 0] < 0.1 * angles[-1, 0] and pos_bound[-1] < 0.5 * abs(
        hist["theirs_pos"][-1, 0]
    )

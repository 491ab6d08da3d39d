"""The PX4-compatible autopilot emulator, spoken to with real MAVLink 2 bytes over UDP.

The peer is pymavlink's own connection (mavutil, as MAVProxy uses it) on a free 127.0.0.1
port; the emulator is stepped by hand on a simulated clock (dt = 20 ms), so every time bound
below is in simulated seconds. Expected values come from PX4's documentation (mode numbers
and the main << 16 | sub << 24 layout, parameter names, the 21196 force-arm magic, the
INT32 byte-wise parameter encoding), not from the emulator's constants.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from agent.links.frames import GeodeticOrigin, geodetic_to_enu  # noqa: E402
from sim.autopilot.core import Px4Autopilot  # noqa: E402
from sim.autopilot.udp import Px4UdpEndpoint, SitlPorts  # noqa: E402
from sim.autopilot.vehicle import KinematicVehicle  # noqa: E402

DT_S = 0.02
ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
# PX4 documentation (px4_custom_mode.h): main modes and AUTO sub modes.
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_RESULT = {"ACCEPTED": 0, "TEMPORARILY_REJECTED": 1, "DENIED": 2, "UNSUPPORTED": 3}
LANDED = {"ON_GROUND": 1, "IN_AIR": 2, "TAKEOFF": 3, "LANDING": 4}


def px4_custom_mode(main: str, sub: str | None = None) -> int:
    """PX4's layout: union {uint16 reserved; uint8 main_mode; uint8 sub_mode} little-endian."""
    sub_mode = PX4_AUTO_SUB[sub] if sub else 0
    return (PX4_MAIN[main] << 16) | (sub_mode << 24)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Bench:
    """An emulated vehicle and a pymavlink peer (system 255, as a ground station or API)."""

    def __init__(self, *, key: bytes | None = None, peer_key: bytes | None = None, **kw) -> None:
        port = free_udp_port()
        self.peer = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
        )
        if peer_key is not None:
            self.peer.setup_signing(peer_key, sign_outgoing=True)
        start = kw.pop("start_enu_m", (0.0, 0.0, 0.0))
        self.vehicle = KinematicVehicle(start)
        self.ap = Px4Autopilot(ORIGIN, **kw)
        self.gcs_port = free_udp_port()
        self.endpoint = Px4UdpEndpoint(
            self.ap, SitlPorts(0, port, 0, self.gcs_port), signing_key=key
        )
        self.now_s = 0.0
        self.received: list = []
        self.step()  # the first heartbeat tells the peer where the emulator is
        self.drain()

    def close(self) -> None:
        self.endpoint.close()
        self.peer.close()

    def drain(self) -> list:
        got = []
        for _ in range(10_000):
            m = self.peer.recv_match(blocking=False)
            if m is None:
                break
            if m.get_type() != "BAD_DATA":
                got.append(m)
        self.received += got
        return got

    def step(self, n: int = 1, on_step: Callable[[], None] | None = None) -> None:
        for _ in range(n):
            if on_step is not None:
                on_step()
            self.now_s += DT_S
            sp = self.endpoint.step(self.now_s, self.vehicle.state())
            self.vehicle.step(DT_S, sp)
            self.drain()

    def wait_for(
        self, kind: str, max_s: float = 2.0, pred=lambda m: True, on_step=None, since=None
    ):
        start = len(self.received) if since is None else since
        for _ in range(round(max_s / DT_S)):
            for m in self.received[start:]:
                if m.get_type() == kind and pred(m):
                    return m
            start = len(self.received)
            self.step(1, on_step)
        return None

    def command(self, cmd: int, *params: float) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.peer.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.wait_for("COMMAND_ACK", 1.0, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def heartbeat(self):
        return self.wait_for("HEARTBEAT", 1.5, lambda m: m.get_srcSystem() == 1)

    def set_param(self, name: str, value: float, mav_type: int) -> float | None:
        self.peer.mav.param_set_send(1, 1, name.encode(), value, mav_type)
        reply = self.wait_for("PARAM_VALUE", 1.0, lambda m: m.param_id == name)
        return None if reply is None else reply.param_value

    def z_up_m(self) -> float:
        return self.vehicle.state().position_enu_m[2]


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.close()


def int32_bytewise(value: int) -> float:
    # PX4 sends INT32 parameters as the int's bytes reinterpreted as the float.
    return struct.unpack("<f", struct.pack("<i", value))[0]


def arm(b: Bench) -> int | None:
    return b.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)


def takeoff(b: Bench) -> None:
    assert arm(b) == MAV_RESULT["ACCEPTED"]
    assert b.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == 0
    # Default MIS_TAKEOFF_ALT 2.5 m at MPC_TKO_SPEED 1.5 m/s: about 2 s plus the lag; 8 s bound.
    b.step(round(8.0 / DT_S))


def test_heartbeat_identifies_px4_with_documented_mode(bench: Bench) -> None:
    hb = bench.heartbeat()
    assert hb is not None and hb.autopilot == MAV_AUTOPILOT_PX4
    assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == px4_custom_mode("AUTO", "LOITER")  # PX4 boots in Hold here
    assert not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED


def test_arm_is_acked_and_the_vehicle_reports_armed_and_home(bench: Bench) -> None:
    assert arm(bench) == MAV_RESULT["ACCEPTED"]
    hb = bench.heartbeat()
    assert hb is not None and hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED
    home = bench.wait_for("HOME_POSITION", 3.0)
    assert home is not None
    # Home is where the vehicle stands: the origin (1e-7 deg, 1 mm: the wire's resolution).
    assert home.latitude == round(ORIGIN.lat_deg * 1e7)
    assert home.altitude == round(ORIGIN.alt_m * 1000)


@pytest.mark.parametrize(
    ("kw", "reason_word"),
    [({"battery_fraction": 0.10}, "battery"), ({}, "position")],
)
def test_denied_arm_gives_the_reason(kw: dict, reason_word: str) -> None:
    b = Bench(**kw)
    try:
        if reason_word == "position":
            b.vehicle.position_valid = False
        mark = len(b.received)
        assert arm(b) == MAV_RESULT["DENIED"]
        text = b.wait_for("STATUSTEXT", 0.5, lambda m: "denied" in m.text.lower(), since=mark)
        assert text is not None and reason_word in text.text.lower()
        hb = b.heartbeat()
        assert hb is not None and not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED
        # PX4's force-arm magic (param2 = 21196) overrides the checks.
        assert b.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == 0
        assert b.ap.armed
    finally:
        b.close()


def test_takeoff_climbs_to_mis_takeoff_alt_and_land_lands_and_disarms(bench: Bench) -> None:
    bench.received.clear()
    takeoff(bench)
    # Climbs to MIS_TAKEOFF_ALT (2.5 m by PX4's default); done within 0.2 m, then it holds.
    assert bench.z_up_m() == pytest.approx(2.5, abs=0.25)
    states = [m.landed_state for m in bench.received if m.get_type() == "EXTENDED_SYS_STATE"]
    assert LANDED["TAKEOFF"] in states and states[-1] == LANDED["IN_AIR"]
    hb = bench.heartbeat()
    assert hb is not None and hb.custom_mode == px4_custom_mode("AUTO", "LOITER")
    lpos = bench.wait_for("LOCAL_POSITION_NED")
    assert lpos is not None and lpos.z == pytest.approx(-bench.z_up_m(), abs=0.05)  # NED: down

    assert bench.command(mavutil.mavlink.MAV_CMD_NAV_LAND) == 0
    bench.received.clear()
    touchdown_s = None
    for _ in range(round(10.0 / DT_S)):  # 2.5 m at MPC_LAND_SPEED 0.7 m/s: ~3.6 s
        bench.step()
        if touchdown_s is None and bench.vehicle.state().on_ground:
            touchdown_s = bench.now_s
        if not bench.ap.armed:
            break
    assert touchdown_s is not None and bench.z_up_m() == 0.0
    # Disarmed COM_DISARM_LAND (2 s, PX4's default) after touchdown; the autopilot sees the
    # touchdown one step late (it reads the state before the vehicle moves) and the float
    # comparison can cost one more step: 2 s to 2 s + 2 dt.
    assert 2.0 <= bench.now_s - touchdown_s <= 2.0 + 2 * DT_S + 1e-9
    states = [m.landed_state for m in bench.received if m.get_type() == "EXTENDED_SYS_STATE"]
    assert LANDED["LANDING"] in states and states[-1] == LANDED["ON_GROUND"]


@pytest.mark.parametrize(("main", "sub"), [("POSCTL", None), ("AUTO", "LOITER"), ("MANUAL", None)])
def test_mode_change_by_command_and_by_set_mode(bench: Bench, main: str, sub: str | None) -> None:
    # MAV_CMD_DO_SET_MODE as MAVSDK sends it: param1 = custom mode flag, param2 main, param3 sub.
    result = bench.command(
        mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_MAIN[main], PX4_AUTO_SUB[sub] if sub else 0
    )
    assert result == 0
    bench.received.clear()
    hb = bench.heartbeat()
    assert hb is not None and hb.custom_mode == px4_custom_mode(main, sub)
    # SET_MODE as MAVProxy sends it: the packed custom mode.
    bench.peer.mav.set_mode_send(1, 1, px4_custom_mode("AUTO", "LOITER"))
    bench.received.clear()
    bench.step(round(1.2 / DT_S))
    hbs = [m for m in bench.received if m.get_type() == "HEARTBEAT"]
    assert hbs and hbs[-1].custom_mode == px4_custom_mode("AUTO", "LOITER")


def test_unknown_mode_and_command_are_unsupported(bench: Bench) -> None:
    assert bench.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 99, 0) == 3
    assert bench.command(mavutil.mavlink.MAV_CMD_DO_FENCE_ENABLE, 1) == 3


def offboard_sender(b: Bench, north: float, east: float, down: float) -> Callable[[], None]:
    mask = 0b0000_1111_1111_1000  # position only, yaw and yaw rate ignored (MAVLink spec bits)

    def send() -> None:
        b.peer.mav.set_position_target_local_ned_send(
            0,
            1,
            1,
            mavutil.mavlink.MAV_FRAME_LOCAL_NED,
            mask,
            north,
            east,
            down,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    return send


def every(n: int, f: Callable[[], None]) -> Callable[[], None]:
    count = [0]

    def g() -> None:
        if count[0] % n == 0:
            f()
        count[0] += 1

    return g


def test_offboard_needs_a_setpoint_stream_then_flies_it(bench: Bench) -> None:
    takeoff(bench)
    offboard = (mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_MAIN["OFFBOARD"], 0)
    mark = len(bench.received)
    assert bench.command(*offboard) == MAV_RESULT["TEMPORARILY_REJECTED"]
    assert bench.wait_for("STATUSTEXT", 0.5, lambda m: "offboard" in m.text.lower(), since=mark)
    send = every(5, offboard_sender(bench, 4.0, -3.0, -5.0))  # 10 Hz, as PX4 asks (> 2 Hz)
    bench.step(round(1.0 / DT_S), send)
    bench.peer.mav.command_long_send(1, 1, *offboard[:1], 0, *offboard[1:], 0, 0, 0, 0)
    ack = bench.wait_for("COMMAND_ACK", 1.0, lambda m: m.command == offboard[0], on_step=send)
    assert ack is not None and ack.result == 0
    bench.step(round(8.0 / DT_S), send)
    # The NED setpoint (4 N, -3 E, 5 m up) is ENU (-3, 4, 5) in the sim, to 5 cm after 8 s
    # (first-order convergence with a 0.67 s time constant and 5 m/s cruise).
    assert bench.vehicle.state().position_enu_m == pytest.approx((-3.0, 4.0, 5.0), abs=0.05)
    lpos = bench.wait_for("LOCAL_POSITION_NED", on_step=send)
    assert (lpos.x, lpos.y, lpos.z) == pytest.approx((4.0, -3.0, -5.0), abs=0.05)
    hb = bench.heartbeat()
    assert hb is not None and hb.custom_mode == px4_custom_mode("OFFBOARD")


@pytest.mark.parametrize("regain", [False, True])
def test_offboard_loss_holds_then_lands_per_parameters(bench: Bench, regain: bool) -> None:
    assert bench.set_param("COM_OBL_RC_ACT", int32_bytewise(4), 6) == int32_bytewise(4)  # Land
    assert bench.set_param("COM_OF_LOSS_T", 0.5, 9) == 0.5
    assert bench.set_param("COM_FAIL_ACT_T", 2.0, 9) == 2.0
    takeoff(bench)
    send = every(5, offboard_sender(bench, 0.0, 0.0, -4.0))
    bench.step(round(1.0 / DT_S), send)
    assert bench.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_MAIN["OFFBOARD"], 0) == 0
    bench.step(round(2.0 / DT_S), send)
    send()  # the last setpoint, received at the next step
    bench.step()
    last_sp_s = bench.now_s
    hold_s = land_s = None
    for _ in range(round(6.0 / DT_S)):
        if regain and hold_s is not None and bench.now_s - hold_s > 1.0:
            send()
        bench.step()
        nav = bench.ap.nav_state.name
        if hold_s is None and nav == "LOITER":
            hold_s = bench.now_s
        if land_s is None and nav == "LAND":
            land_s = bench.now_s
    # Hold once no setpoint came for COM_OF_LOSS_T (first step past it), land COM_FAIL_ACT_T
    # later; with setpoints back during the hold it returns to OFFBOARD instead.
    assert hold_s is not None and 0.5 < hold_s - last_sp_s <= 0.5 + DT_S + 1e-9
    if regain:
        assert land_s is None and bench.ap.nav_state.name == "OFFBOARD"
        return
    assert land_s is not None and land_s - hold_s == pytest.approx(2.0, abs=DT_S + 1e-9)
    bench.step(round(8.0 / DT_S))  # 4 m at 0.7 m/s
    assert bench.vehicle.state().on_ground and not bench.ap.armed


def test_return_climbs_flies_home_and_lands(bench: Bench) -> None:
    assert bench.set_param("RTL_RETURN_ALT", 6.0, 9) == 6.0
    takeoff(bench)
    send = every(5, offboard_sender(bench, 10.0, 5.0, -3.0))
    bench.step(round(1.0 / DT_S), send)
    assert bench.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_MAIN["OFFBOARD"], 0) == 0
    bench.step(round(6.0 / DT_S), send)
    assert bench.command(mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    max_up = 0.0
    for _ in range(round(30.0 / DT_S)):
        bench.step()
        max_up = max(max_up, bench.z_up_m())
        if not bench.ap.armed:
            break
    east, north, up = bench.vehicle.state().position_enu_m
    assert max_up >= 6.0 - 0.25 and up == 0.0 and not bench.ap.armed
    assert math.hypot(east, north) < 0.6  # home reached to ARRIVED_M plus the landing drift


def test_parameter_protocol_round_trip_and_effect(bench: Bench) -> None:
    bench.peer.mav.param_request_list_send(1, 1)
    bench.step(5)
    values = [m for m in bench.received if m.get_type() == "PARAM_VALUE"]
    names = {m.param_id for m in values}
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_XY_CRUISE", "MIS_TAKEOFF_ALT"} <= names
    assert sorted(m.param_index for m in values) == list(range(values[0].param_count))
    assert bench.set_param("MPC_XY_CRUISE", 2.0, 9) == 2.0
    assert bench.set_param("MPC_XY_CRUISE", 500.0, 9) == 2.0  # out of bounds: unchanged
    bench.peer.mav.param_request_read_send(1, 1, b"MPC_XY_CRUISE", -1)
    assert bench.wait_for("PARAM_VALUE", 1.0, lambda m: m.param_id == "MPC_XY_CRUISE")
    # The effect: a far offboard target is flown at MPC_XY_CRUISE, not the 5 m/s default.
    takeoff(bench)
    send = every(5, offboard_sender(bench, 100.0, 0.0, -2.5))
    bench.step(round(1.0 / DT_S), send)
    assert bench.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_MAIN["OFFBOARD"], 0) == 0
    speeds = []
    for _ in range(round(5.0 / DT_S)):
        bench.step(1, send)
        vx, vy, _ = bench.vehicle.state().velocity_enu_mps
        speeds.append(math.hypot(vx, vy))
    assert 1.9 < max(speeds) <= 2.0 + 1e-9


def test_autopilot_version_on_request(bench: Bench) -> None:
    mark = len(bench.received)
    assert bench.command(mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 148) == 0
    version = bench.wait_for("AUTOPILOT_VERSION", 0.5, since=mark)
    assert version is not None
    assert version.capabilities & 8192 and version.capabilities & 16  # MAVLINK2, BYTEWISE


def test_global_position_from_the_origin() -> None:
    b = Bench(start_enu_m=(30.0, 40.0, 0.0))
    try:
        gpos = b.wait_for("GLOBAL_POSITION_INT", 0.5)
        assert gpos is not None
        e, n, u = geodetic_to_enu(ORIGIN, gpos.lat * 1e-7, gpos.lon * 1e-7, gpos.alt * 1e-3)
        # 1e-7 deg is 1.1 cm of latitude: the wire's resolution bounds the error.
        assert (e, n, u) == pytest.approx((30.0, 40.0, 0.0), abs=0.015)
    finally:
        b.close()


@pytest.mark.parametrize(
    ("peer_key", "accepted"), [(b"k" * 32, True), (None, False), (b"x" * 32, False)]
)
def test_signing_accepts_only_the_right_key(peer_key: bytes | None, accepted: bool) -> None:
    b = Bench(key=b"k" * 32, peer_key=peer_key)
    try:
        result = arm(b)
        if accepted:
            assert result == 0 and b.ap.armed
        else:
            assert result is None and not b.ap.armed and b.endpoint.rejected_frames > 0
    finally:
        b.close()


def test_kinematic_vehicle_first_order_response() -> None:
    # A constant velocity setpoint from rest: v(t) = v_c (1 - exp(-t / tau)) in closed form,
    # and p(t) = sum of v dt (explicit Euler on the exact velocity samples). Exact to rounding.
    from sim.autopilot.vehicle import InnerSetpoint

    tau, dt = 0.3, 0.01
    v = KinematicVehicle((0.0, 0.0, 5.0), tau_s=tau)
    sp = InnerSetpoint(True, velocity_enu_mps=(1.0, -0.5, 0.0))
    x = 0.0
    for k in range(1, 101):
        v.step(dt, sp)
        want = 1.0 - math.exp(-k * dt / tau)
        x += want * dt
        assert v.state().velocity_enu_mps[0] == pytest.approx(want, abs=1e-12)
        assert v.state().velocity_enu_mps[1] == pytest.approx(-0.5 * want, abs=1e-12)
    assert v.state().position_enu_m[0] == pytest.approx(x, abs=1e-12)
    # The ground stops a descent: z never below 0, and on_ground once there (5 m at 1 m/s
    # plus the lag: 8 s is ample).
    for _ in range(800):
        v.step(dt, InnerSetpoint(True, velocity_enu_mps=(0.0, 0.0, -1.0)))
    assert v.state().position_enu_m[2] == 0.0 and v.state().on_ground


def test_unmodified_mavsdk_flies_the_emulator() -> None:
    # MAVSDK (the `mavsdk` wheel's own C++ library, unmodified) as the peer: discover, health,
    # arm, takeoff, offboard to a NED target, stop, land; each step checks its effect on the
    # emulated vehicle (tests/bench/bench_mavsdk_emulator.py). In a subprocess: a crash in
    # MAVSDK's threads must fail this test, not the whole run.
    pytest.importorskip("mavsdk")
    root = Path(__file__).resolve().parents[2]
    script = root / "tests" / "bench" / "bench_mavsdk_emulator.py"
    run = subprocess.run(
        [
            sys.executable,
            str(script),
            "--port",
            str(free_udp_port()),
            "--speedup",
            "4",
            "--ephemeral",
        ],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = [ln for ln in run.stdout.splitlines() if ln.startswith(("OK", "FAIL"))]
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert len(lines) == 9 and all(ln.startswith("OK") for ln in lines)


def test_ground_station_channel_gets_telemetry_and_its_own_acks() -> None:
    # Two peers at once, as in PX4 SITL: the offboard API on one port, a ground station on the
    # other. Both get heartbeats; an ack goes back only to the channel that sent the command.
    b = Bench()
    gcs_port = b.gcs_port
    gcs = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{gcs_port}", source_system=254, source_component=190, dialect="common"
    )
    try:
        got: list = []

        def drain_gcs() -> None:
            for _ in range(1000):
                m = gcs.recv_match(blocking=False)
                if m is None:
                    return
                got.append(m)

        b.step(60, drain_gcs)  # 1.2 s: at least one 1 Hz heartbeat
        assert any(m.get_type() == "HEARTBEAT" for m in got)
        gcs.mav.command_long_send(
            1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        b.received.clear()
        b.step(5, drain_gcs)
        assert b.ap.armed
        assert any(m.get_type() == "COMMAND_ACK" and m.result == 0 for m in got)
        assert not any(m.get_type() == "COMMAND_ACK" for m in b.received)
    finally:
        gcs.close()
        b.close()

"""The quadrotor agent on an autopilot link (agent/autopilot_node.py), with real MAVLink bytes
on 127.0.0.1: the PX4 emulator (sim.autopilot) flying a kinematic vehicle in a background
thread at SPEEDUP x real time, the agent's MavlinkLink, AutopilotDriver and node in the test.

Every clock the agent sees is the emulator's simulated time (the link's and the driver's
clocks read it), so the bounds below are in simulated seconds and derived from the
parameters, never from wall time. The oracle is the emulator: its mode, its vehicle's true
position, the setpoints it received.
"""

from __future__ import annotations

import math
import os
import socket
import time
from pathlib import Path
from typing import Any

import msgspec
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from agent.autopilot_node import AutopilotQuadNode  # noqa: E402
from agent.config import agent_config  # noqa: E402
from agent.links.autopilot_driver import AutopilotDriver  # noqa: E402
from agent.links.frames import GeodeticOrigin  # noqa: E402
from agent.links.mavlink import MavlinkLink  # noqa: E402
from agent.pipeline.autopilot import (  # noqa: E402
    AUTOPILOT_LOST,
    PILOT_TAKEOVER,
    Action,
    AutopilotOrders,
    AutopilotParams,
    Phase,
)
from messages.command import GoTo, Hold, Land  # noqa: E402
from messages.header import Header  # noqa: E402
from messages.keys import Keys  # noqa: E402
from messages.scenario import load_scenario  # noqa: E402
from messages.sim import CameraFrame, Fix  # noqa: E402
from messages.vehicle import Health, HealthLevel, Mode  # noqa: E402
from sim.autopilot.core import Px4Autopilot  # noqa: E402
from sim.autopilot.px4_modes import NavState  # noqa: E402
from sim.autopilot.runner import AutopilotRunner  # noqa: E402
from sim.autopilot.udp import Px4UdpEndpoint, SitlPorts  # noqa: E402
from sim.autopilot.vehicle import KinematicVehicle  # noqa: E402

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"
ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
SPEEDUP = 4.0
LOOP_WALL_S = 0.01  # the agent's loop; at SPEEDUP that is 0.04 simulated s per tick at most
HEARTBEAT_PERIOD_S = 1.0  # PX4 (and the emulator) heartbeat at 1 Hz
HEALTH_PERIOD_S = 1.0  # the agent reports its health at 1 Hz (agent/reports.py)
NS = 1_000_000_000


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Rig:
    """The emulator and one agent (vehicle 1 of city3d, alone) talking MAVLink over UDP."""

    def __init__(
        self,
        params: AutopilotParams | None = None,
        ap_params: dict[str, float] | None = None,
        camera: bool = False,
    ) -> None:
        self.camera = camera  # the overhead camera sees the vehicle (fixes to the node)
        scenario, text = load_scenario(CITY3D)
        scenario = msgspec.structs.replace(scenario, vehicles=scenario.vehicles[:1], targets=[])
        start = scenario.vehicles[0]
        self.offboard_port, self.gcs_port = free_udp_port(), free_udp_port()
        self.ap = Px4Autopilot(ORIGIN, params=ap_params)
        self.vehicle = KinematicVehicle((start.x_m, start.y_m, 0.0), start.yaw_rad)
        ports = SitlPorts(0, self.offboard_port, 0, self.gcs_port)
        self.endpoint = Px4UdpEndpoint(self.ap, ports)
        self.runner = AutopilotRunner(self.endpoint, self.vehicle, speedup=SPEEDUP).start()
        self.link = MavlinkLink(
            f"udpin://127.0.0.1:{self.offboard_port}",
            origin=ORIGIN,
            command_timeout_s=0.5,
            clock=self.sim_s,
        )
        self.driver = AutopilotDriver(self.link, start.id, clock=self.sim_s)
        config = agent_config(scenario, text)
        self.node = AutopilotQuadNode(start.id, scenario, config, Keys("t"), params)
        self.inbox: list[Any] = []
        self.health: list[Health] = []
        self.orders: list[AutopilotOrders] = []
        self.command_id = 0

    def sim_s(self) -> float:
        return self.runner.sim_time_s

    def close(self) -> None:
        self.link.close()
        self.runner.stop()
        self.endpoint.close()

    def tick(self) -> None:
        """One turn of the agent's loop (as agent/autopilot_serve.py runs it)."""
        reading = self.driver.reading()
        inbox, self.inbox = self.inbox, []
        if self.camera:
            x, y, z = self.true_position()
            fix = Fix(object_kind="vehicle", object_id="1", x_m=x, y_m=y, z_m=z, yaw_rad=0.0)
            header = Header(stamp_ns=0, sender="camera", seq=0)
            capture_ns = int(self.sim_s() * NS)
            inbox.append(
                CameraFrame(header=header, capture_ns=capture_ns, fixes=(fix,), position_std_m=0.01)
            )
        if reading is not None:
            inbox.append(reading)
        for _key, message in self.node.step(inbox):
            if isinstance(message, AutopilotOrders):
                self.orders.append(message)
                for action in self.driver.apply(message):
                    self.node.refused(action)
            elif isinstance(message, Health):
                self.health.append(message)
        time.sleep(LOOP_WALL_S)

    def run_until(self, done: Any, sim_s: float) -> bool:
        """Tick until done() or sim_s more simulated seconds."""
        end_s = self.sim_s() + sim_s
        while self.sim_s() < end_s:
            self.tick()
            if done():
                return True
        return False

    def command(self, kind: type, **fields: Any) -> None:
        self.command_id += 1
        header = Header(stamp_ns=0, sender="test", seq=self.command_id)
        self.inbox.append(kind(header=header, vehicle_id=1, command_id=self.command_id, **fields))

    def goto(self, x_m: float, y_m: float, z_m: float) -> None:
        self.command(GoTo, target_id="leg", x_m=x_m, y_m=y_m, z_m=z_m)

    def true_position(self) -> tuple[float, float, float]:
        return self.vehicle.state().position_enu_m

    def stamp_s(self) -> float:
        return (self.node.estimation.last_stamp_ns or 0) / NS


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def fly_to_hover(rig: Rig, goal: tuple[float, float, float]) -> None:
    """Take off and fly to goal: OFFBOARD entered (so setpoints were streaming before, or the
    emulator, like PX4, would have refused it) and the goal reached."""
    assert rig.run_until(lambda: rig.driver.connected, 10.0), "no heartbeat from the emulator"
    rig.goto(*goal)
    assert rig.run_until(lambda: rig.node.mode is Mode.ARRIVED, 60.0), rig.node.autopilot.phase
    print(f"arrived at {rig.sim_s():.1f} simulated s")


def test_streams_switches_follows_a_leg_and_lands(rig: Rig) -> None:
    goal = (3.0, 1.0, 2.5)  # city3d's first street, clear of the buildings (x <= 2 free)
    fly_to_hover(rig, goal)
    # OFFBOARD was accepted at the first request: the emulator refuses it unless setpoints are
    # younger than COM_OF_LOSS_T, as PX4 does, and counts every refusal
    assert rig.ap.rejected_commands == 0
    assert rig.node.autopilot.asked.count(Action.OFFBOARD) == 1
    assert rig.ap.nav_state is NavState.OFFBOARD
    # arrival is judged on the autopilot's estimate (here exact: the emulator's own state),
    # within arrival_tolerance_m (0.05 m) at under arrival_speed_mps (0.1 m/s); the true
    # position moves at most 0.1 m/s x one telemetry period (1/30 s) more
    tolerance_m = rig.node.config.flight.arrival_tolerance_m + 0.1 / 30.0
    assert math.dist(rig.true_position(), goal) <= tolerance_m
    rig.command(Land)
    landed = rig.run_until(lambda: not rig.ap.armed, 30.0)
    assert landed and rig.vehicle.state().on_ground
    # the agent hears of the disarm at the next heartbeat
    assert rig.run_until(
        lambda: rig.node.autopilot.phase is Phase.ON_GROUND, 2 * HEARTBEAT_PERIOD_S
    )
    assert rig.node.autopilot.asked.count(Action.LAND) == 1
    assert rig.node.mode is Mode.LANDED and not rig.node.airborne
    # the landing is the autopilot's: straight down from where it hovered
    assert math.dist(rig.true_position()[:2], goal[:2]) < 0.1


def test_heartbeat_lost_stops_setpoints_and_reports_critical(rig: Rig) -> None:
    fly_to_hover(rig, (1.0, 1.0, 2.0))
    timeout_s = rig.node.autopilot.params.heartbeat_timeout_s
    rig.endpoint.channels[0].send = lambda msg: None  # the autopilot's side goes silent
    cut_s = rig.stamp_s()
    critical = lambda: any(h.level is HealthLevel.CRITICAL for h in rig.health)  # noqa: E731
    # the last heartbeat came at most one period before the cut; the loss is declared
    # timeout_s after it (within a tick) and reported at the next 1 Hz health report
    bound_s = timeout_s + 0.1 + HEALTH_PERIOD_S
    assert rig.run_until(critical, bound_s + 1.0)
    report = next(h for h in rig.health if h.level is HealthLevel.CRITICAL)
    reported_s = report.header.stamp_ns / NS
    assert timeout_s - HEARTBEAT_PERIOD_S <= reported_s - cut_s <= bound_s
    assert AUTOPILOT_LOST in report.fault_codes
    assert rig.node.autopilot.phase is Phase.LOST
    # no setpoint left the agent after the loss: the emulator's offboard failsafe takes over
    # (COM_OF_LOSS_T after the last setpoint: OFFBOARD -> hold)
    loss_s = rig.ap.param("COM_OF_LOSS_T")
    rig.run_until(lambda: False, loss_s + 0.5)
    assert rig.ap._offboard_age_s() > loss_s
    assert rig.ap.nav_state is not NavState.OFFBOARD


def test_pilot_takeover_yields_until_a_command(rig: Rig) -> None:
    fly_to_hover(rig, (1.0, 1.0, 2.0))
    gcs = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{rig.gcs_port}", source_system=255, source_component=190
    )
    try:
        # the agent's loop goes on while the ground station waits for a heartbeat: a blocking
        # wait stopped its setpoints meanwhile (the emulator's clock runs on, at SPEEDUP), and
        # under load the offboard-loss failsafe (COM_OF_LOSS_T) fired first (seen in make test)
        beat = rig.run_until(lambda: gcs.recv_match(type="HEARTBEAT", blocking=False), 5.0)
        assert beat, "no heartbeat reached the ground station"
        asked_before = len(rig.node.autopilot.asked)
        gcs.mav.command_long_send(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0)  # DO_SET_MODE POSCTL
        assert rig.run_until(lambda: rig.ap.nav_state is NavState.POSCTL, 5.0)
        yielded = rig.run_until(lambda: rig.node.autopilot.phase is Phase.YIELDED, 3.0)
        assert yielded and PILOT_TAKEOVER in rig.node.diagnosis.codes
        assert rig.node.diagnosis.level == "critical"
        # central's automatic Land for a critical unit takes nothing back either
        rig.command(Land)
        rig.run_until(lambda: False, 3.0)
        assert rig.ap.nav_state is NavState.POSCTL
        assert len(rig.node.autopilot.asked) == asked_before
        assert rig.ap._offboard_age_s() > 2.0  # no setpoint streamed since the takeover
        # an operator's Hold hands it back: OFFBOARD again, from where the pilot left it
        rig.command(Hold)
        assert rig.run_until(lambda: rig.node.autopilot.phase is Phase.OFFBOARD, 5.0)
        assert rig.ap.nav_state is NavState.OFFBOARD and rig.node.diagnosis.level == "ok"
    finally:
        gcs.close()


@pytest.mark.parametrize("camera", [True, False])
def test_camera_fixes_reach_the_autopilot_as_external_vision(camera: bool) -> None:
    """With EKF2_EV_CTRL = 1 (position from external vision only, as with motion capture)
    the autopilot has a position only while VISION_POSITION_ESTIMATE keeps coming (within
    its 0.5 s timeout), and PX4 arms, takes off and goes OFFBOARD only with one. The agent
    passes each camera fix of its vehicle on: with the camera the leg is flown; without it
    the autopilot never has a position and refuses (the effect, not the message)."""
    rig = Rig(ap_params={"EKF2_EV_CTRL": 1}, camera=camera)
    try:
        rig.run_until(lambda: rig.node.reading is not None, 10.0)
        goal = (3.0, 1.0, 2.5)
        rig.goto(*goal)
        flown = rig.run_until(lambda: math.dist(rig.true_position(), goal) < 0.1, 40.0)
        assert flown is camera
        if camera:
            assert rig.ap.nav_state is NavState.OFFBOARD
        else:
            assert not rig.ap.armed or rig.vehicle.state().on_ground
    finally:
        rig.close()

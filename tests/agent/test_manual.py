"""Mode "driven" (`swarm drive`): the manual stage on its own (clipping, the dead-man on the
vehicle's clock), then the agent in-process against the sim: a Drive command and setpoints
move the true robot along its heading at the speed asked, the dead-man stops it, and the
wall shield keeps a robot driven at a wall off it."""

from __future__ import annotations

import math

import msgspec
import pytest

from agent.pipeline.estimate import RADIUS_CONFIDENT
from agent.pipeline.manual import HOLD, ManualDrive, ManualLimits
from messages.command import Drive, Release
from messages.fence import GeofenceSpec
from messages.header import Header
from messages.operator import ManualControl
from messages.scenario import Scenario
from messages.vehicle import Mode
from tests.agent.loop import Loop

H = Header(stamp_ns=0, sender="central/0", seq=0)
LIMITS = ManualLimits(forward_mps=0.35, yaw_rate_radps=2.5)
DEADMAN_S = 0.5
TICK_S = 0.05  # the sim's default tick (20 Hz)
# The robot's motors (sim/vehicles/diffdrive.py: first-order lag, tau 0.05 s) and its wheel PI
# loops: 1 s after a stop the roll left is far below a millimetre (tests/integration/
# test_operator.py's SETTLE_S); the same settling bounds how far a start lags its setpoint.
SETTLE_S, STILL_M = 1.0, 1e-3


def manual(forward: float, yaw: float = 0.0, seq: int = 1, **kw: float) -> ManualControl:
    return ManualControl(
        header=Header(stamp_ns=0, sender="operator/drive/1", seq=seq),
        vehicle_id=1,
        forward_mps=forward,
        yaw_rate_radps=yaw,
        **kw,
    )


def test_no_setpoint_is_a_hold() -> None:
    assert ManualDrive(LIMITS).step(3.0) == HOLD


def test_a_setpoint_is_clipped_to_the_vehicles_limits() -> None:
    stage = ManualDrive(LIMITS)
    stage.receive(manual(5.0, -9.0, climb_mps=1.0))
    got = stage.step(1.0)
    assert not got.held
    assert (got.forward_mps, got.yaw_rate_radps, got.climb_mps) == (0.35, -2.5, 0.0)


@pytest.mark.parametrize("deadman_s", [0.2, 0.5, 2.0])
def test_the_deadman_holds_once_no_setpoint_has_come_for_its_time(deadman_s: float) -> None:
    stage = ManualDrive(LIMITS)
    stage.receive(manual(0.2, deadman_s=deadman_s))
    assert stage.step(10.0).forward_mps == 0.2  # first seen at 10 s (the vehicle's clock)
    assert not stage.step(10.0 + deadman_s).held  # not older than its dead-man time yet
    assert stage.step(10.0 + deadman_s + TICK_S) == HOLD
    stage.receive(manual(0.1, seq=2, deadman_s=deadman_s))  # a new key: it drives again
    assert stage.step(11.0 + deadman_s).forward_mps == 0.1


def test_a_new_drive_forgets_the_old_setpoint() -> None:
    stage = ManualDrive(LIMITS)
    stage.receive(manual(0.2))
    stage.step(1.0)
    stage.start()
    assert stage.step(1.0) == HOLD


def room(width_m: float = 6.0) -> Scenario:
    return msgspec.convert(
        {
            "name": "room",
            "map": {"width_m": width_m, "height_m": 3.0, "cell_m": 0.1},
            "vehicles": [{"id": 1, "x_m": 0.5, "y_m": 1.5, "yaw_rad": 0.0}],
        },
        Scenario,
    )


def drive(loop: Loop, speed_mps: float, seconds: float) -> None:
    """Send a setpoint every tick for `seconds` of sim time, as `swarm drive` would."""
    until, seq = loop.sim.time_s + seconds, 0
    while loop.sim.time_s < until:
        seq += 1
        loop.extra = [manual(speed_mps, seq=seq, deadman_s=DEADMAN_S)]
        loop.step()


def test_driven_it_moves_along_its_heading_and_the_deadman_stops_it() -> None:
    loop = Loop(room())
    loop.extra = [Drive(header=H, vehicle_id=1, command_id=1)]
    loop.step()
    assert loop.agent.mode is Mode.DRIVEN
    start, speed_mps, seconds = loop.true_xy(), 0.2, 3.0
    drive(loop, speed_mps, seconds)
    stopped_s = loop.sim.time_s  # the last setpoint; the dead-man counts from here
    loop.run_until(lambda: False, stopped_s + DEADMAN_S + TICK_S + SETTLE_S)
    rest = loop.true_xy()
    loop.run_until(lambda: False, loop.sim.time_s + 1.0)
    assert math.dist(rest, loop.true_xy()) < STILL_M  # the dead-man holds it still
    assert loop.states[-1].mode is Mode.DRIVEN and loop.states[-1].manual_hold
    # along the heading (yaw 0: +x) by speed x (setpoints + the dead-man's time); the ramps
    # at the start and at the stop each take at most SETTLE_S of speed, one lost, one gained
    driven_s = seconds + DEADMAN_S
    assert rest[0] - start[0] == pytest.approx(speed_mps * driven_s, abs=speed_mps * SETTLE_S)
    # straight, but open loop on the wheel radii: the nominal ones until learned (the true
    # ones here), then each within two of its confident std (RADIUS_CONFIDENT of nominal):
    # the wheels' speeds differ by at most 4 x that, a curvature of that over the axle, an
    # offset of curvature x length^2 / 2 at the end
    length_m = speed_mps * (driven_s + SETTLE_S)
    curvature = 4 * RADIUS_CONFIDENT / loop.sim.scenario.vehicle.axle_length_m
    assert abs(rest[1] - start[1]) < curvature * length_m**2 / 2


def test_a_robot_driven_at_a_keep_out_zone_stops_short_of_it() -> None:
    """A keep-out band across the room 1 m ahead (x 1.5..2.5 m): driven at it for long enough
    to cross it, the robot's true centre never enters it, and its body stays out too (the
    planning map inflates the zone by the body radius and a margin)."""
    scenario = room()
    band = [[1.5, 0.0], [2.5, 0.0], [2.5, 3.0], [1.5, 3.0]]
    scenario = msgspec.structs.replace(
        scenario, geofence=msgspec.convert({"keep_out": [{"polygon_m": band}]}, GeofenceSpec)
    )
    loop = Loop(scenario)
    loop.extra = [Drive(header=H, vehicle_id=1, command_id=1)]
    loop.step()
    xs = []
    until, seq = loop.sim.time_s + 8.0, 0  # 0.35 m/s x 8 s: 2.8 m, past the band's far side
    while loop.sim.time_s < until:
        seq += 1
        loop.extra = [manual(0.35, seq=seq, deadman_s=DEADMAN_S)]
        loop.step()
        xs.append(loop.true_xy()[0])
    assert max(xs) < 1.5 - loop.sim.scenario.vehicle.body_radius_m
    assert max(xs) > 0.9  # it did drive: from 0.5 m to within the zone's inflated margin


def test_a_robot_driven_at_a_wall_stops_short_of_it() -> None:
    loop = Loop(room(width_m=1.5))  # the map's edge 1 m ahead of the robot
    loop.extra = [Drive(header=H, vehicle_id=1, command_id=1)]
    loop.step()
    drive(loop, 0.35, 6.0)  # long enough to cross the metre twice over
    assert loop.sim.vehicles[1].collisions == 0
    assert loop.true_xy()[0] < 1.5 - loop.sim.scenario.vehicle.body_radius_m
    loop.extra = [Release(header=H, vehicle_id=1, command_id=2)]
    loop.step()
    assert loop.agent.mode is Mode.IDLE

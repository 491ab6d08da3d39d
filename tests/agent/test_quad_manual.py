"""A quadrotor driven by hand (agent/quad_manual.py, agent/quad_node.py), in the real sim and
agent nodes (one process): on the ground it waits with its motors off, a climb takes it off,
forward flies it along its heading at the speed asked, yaw turns that heading, and the
dead-man makes it hover where it caught it. Then the pure part: a building ahead stops it."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np
import pytest

from agent.pipeline.manual import ManualSetpoint
from agent.quad_manual import QuadManual
from messages.command import Drive
from messages.header import Header
from messages.operator import ManualControl
from messages.scenario import load_scenario
from messages.vehicle import Mode
from sim.batch import BatchRun

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"
DEADMAN_S, TICK_S = 0.5, 0.01  # the quadrotor's tick: 100 Hz
# The cascade (agent/control/cascade_gains.py): the position loop's 1.2 /s horizontally is
# the slowest; after 5 of its time constants (4.2 s) less than 1 % of a step is left: the
# dead-man's hover point is reached. The velocity loop's 3 /s: a start lags the speed asked
# by at most 5 of its time constants (1.7 s) of it.
SETTLE_S, LAG_S = 5 / 1.2, 5 / 3.0
HOVER_M = 0.05  # issue 9's hover (tests/agent/test_quad_node.py)
SPEED_MPS, CLIMB_MPS, YAW_RATE_RADPS = 0.5, 0.5, 0.5  # within the flight's limits


class Pilot:
    """A batch run of vehicle 1 alone and the setpoints sent to it, one per tick."""

    def __init__(self) -> None:
        scenario, _ = load_scenario(CITY3D)
        scenario = msgspec.structs.replace(scenario, vehicles=scenario.vehicles[:1], targets=())
        self.run, self.seq = BatchRun(scenario), 0
        self.quad, self.agent = self.run.sim.quads[1], self.run.agents[1]

    def order_drive(self) -> None:
        header = Header(stamp_ns=0, sender="central/0", seq=1)
        self.run.inboxes[1].append(Drive(header=header, vehicle_id=1, command_id=5))
        self.run.step()

    def fly(self, seconds: float, forward: float = 0.0, climb: float = 0.0) -> None:
        """Send a setpoint every tick for `seconds`, then none until it hovers again."""
        until = self.run.sim.time_s + seconds
        while self.run.sim.time_s < until:
            self.seq += 1
            header = Header(stamp_ns=0, sender="operator/drive/1", seq=self.seq)
            self.run.inboxes[1].append(
                ManualControl(
                    header=header,
                    vehicle_id=1,
                    forward_mps=forward,
                    yaw_rate_radps=0.0,
                    climb_mps=climb,
                    deadman_s=DEADMAN_S,
                )
            )
            self.run.step()
        self.wait(DEADMAN_S + SETTLE_S)

    def wait(self, seconds: float) -> None:
        until = self.run.sim.time_s + seconds
        while self.run.sim.time_s < until:
            self.run.step()

    def position(self) -> np.ndarray:
        return np.array(self.quad.state.position_m, dtype=float)


def test_driven_by_hand_it_takes_off_flies_its_heading_and_hovers_on_the_deadman() -> None:
    pilot = Pilot()
    pilot.order_drive()
    assert pilot.agent.mode is Mode.DRIVEN
    pilot.wait(0.5)
    assert pilot.quad.command_radps.max() == 0.0 and pilot.quad.state.on_ground  # no key yet

    # climb: it rises by climb x (setpoints + dead-man), less what the start lags
    pilot.fly(2.0, climb=CLIMB_MPS)
    up, asked_m = pilot.position(), CLIMB_MPS * (2.0 + DEADMAN_S)
    assert asked_m - CLIMB_MPS * LAG_S < up[2] < asked_m + HOVER_M

    # forward along its heading (yaw 0: +x), then it hovers where the dead-man caught it
    pilot.fly(2.0, forward=SPEED_MPS)
    there, asked_m = pilot.position(), SPEED_MPS * (2.0 + DEADMAN_S)
    assert asked_m - SPEED_MPS * LAG_S < there[0] - up[0] < asked_m + HOVER_M
    assert abs(there[1] - up[1]) < 2 * HOVER_M and abs(there[2] - up[2]) < 2 * HOVER_M
    pilot.wait(1.0)
    assert np.linalg.norm(pilot.position() - there) < HOVER_M  # the dead-man hovers it
    assert pilot.agent.mission.manual_hold
    assert pilot.run.sim.crashes == []


FREE = lambda _p: True  # noqa: E731 - open sky


def test_forward_is_along_the_yaw_setpoint_which_the_yaw_rate_turns() -> None:
    manual, here = QuadManual(), np.array([1.0, 1.0, 2.0])
    setpoint = ManualSetpoint(SPEED_MPS, YAW_RATE_RADPS, 0.0, held=False)
    yaw = 0.0
    for _ in range(100):  # 1 s of ticks
        out = manual.step(setpoint, here, yaw, True, TICK_S, FREE)
        yaw = out.yaw_rad
    assert yaw == pytest.approx(YAW_RATE_RADPS * 1.0)
    vx, vy, vz = out.velocity_mps
    assert (vx, vy, vz) == pytest.approx((SPEED_MPS * math.cos(yaw), SPEED_MPS * math.sin(yaw), 0))
    held = manual.step(ManualSetpoint(), here + 0.3, yaw, True, TICK_S, FREE)  # the dead-man
    assert held.velocity_mps == (0.0, 0.0, 0.0) and held.position_m == (1.3, 1.3, 2.3)
    later = manual.step(ManualSetpoint(), here + 0.5, yaw, True, TICK_S, FREE)
    assert later.position_m == held.position_m  # it hovers where the dead-man caught it


def test_a_building_ahead_stops_the_forward_part_and_the_floor_the_descent() -> None:
    manual = QuadManual()
    here = np.array([1.0, 1.0, 2.0])
    wall_ahead = lambda p: p[0] < 1.3  # noqa: E731 - a building 0.3 m ahead (+x)
    out = manual.step(ManualSetpoint(0.5, 0.0, 0.2, held=False), here, 0.0, True, 0.01, wall_ahead)
    assert out.velocity_mps == (0.0, 0.0, 0.2) and out.position_m == (1.0, 1.0, 2.0)
    floor = lambda p: p[2] > 1.9  # noqa: E731 - the floor margin 0.1 m below
    out = manual.step(ManualSetpoint(0.0, 0.0, -0.2, held=False), here, 0.0, True, 0.01, floor)
    assert out.velocity_mps == (0.0, 0.0, 0.0)
    low = np.array([1.0, 1.0, 0.0])  # on the ground, under the floor margin: it may climb out
    out = manual.step(ManualSetpoint(0.0, 0.0, 0.5, held=False), low, 0.0, False, 0.01, floor)
    assert out.airborne and out.velocity_mps == (0.0, 0.0, 0.5)
    assert not manual.step(ManualSetpoint(), low, 0.0, False, 0.01, floor).airborne

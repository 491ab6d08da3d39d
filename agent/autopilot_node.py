"""The quadrotor's agent on an autopilot-level link (PX4 or ArduPilot flies the vehicle).

The same mission, planning, bidding, avoidance, Intent and reports as QuadAgentNode; two
stages differ (agent/pipeline/autopilot.py):

- estimate: the autopilot's (an AutopilotReading from LOCAL_POSITION_NED and ATTITUDE, in the
  map's ENU) instead of the agent's own IMU/camera estimator;
- control: the carrot (after avoidance) as a position/velocity/yaw setpoint, and arm, take-off
  and land as the autopilot's commands (AutopilotOrders), instead of the rotor-speed cascade.
  Landing is the autopilot's LAND; the link's failsafes (autopilot lost, a pilot taking over)
  are the node's health.

`step(inbox) -> outbox` like QuadAgentNode, with AutopilotReading in place of Sensors and
AutopilotOrders in place of Actuation. No transport here: agent/autopilot_serve.py drives it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from agent.config import AgentConfig
from agent.estimation.quad_estimator import QuadEstimate
from agent.mission import Event
from agent.pipeline import NS
from agent.pipeline.autopilot import (
    Action,
    AutopilotOrders,
    AutopilotParams,
    AutopilotReading,
    AutopilotStage,
    FlightWish,
    Phase,
    Setpoint,
    VisionFix,
    vision_fixes,
)
from agent.quad_node import DEFAULT_DT_S, QuadAgentNode
from messages.central import BidRequest
from messages.command import FollowRoute, GoTo, Hold, Land, Release
from messages.keys import Keys
from messages.scenario import Scenario
from messages.sim import CameraFrame
from messages.vehicle import Intent, Mode

# Commands that hand a yielded vehicle back to the agent. Not Land: central sends it by itself
# to a vehicle that reports critical, and a landing is the pilot's (or autopilot's) to fly.
RESUMING_COMMANDS = (GoTo, FollowRoute, Hold, Release)
# What the autopilot's link adds between a neighbour's move and this vehicle's answer: the
# state it reads is up to a LOCAL_POSITION_NED period old, and its setpoint reaches the
# autopilot up to a stream period late (the rates agent/links/mavlink.py asks and sends).
# Two vehicles closing at their top speed close 2 v_max times that more than the avoider, on
# the low-level link, plans for: its separation margin grows by as much. Without it, a
# quadrotor passing one that hovered at its target came 0.62 m close (0.70 m is contact) in a
# real-time MAVLink run of city3d (the avoider planned 0.80 m).
LINK_STATE_PERIOD_S = 1.0 / 30.0
LINK_SETPOINT_PERIOD_S = 1.0 / 20.0


def estimate_of(reading: AutopilotReading) -> QuadEstimate:
    """The autopilot's estimate in the shape the quadrotor's stages read. LOCAL_POSITION_NED
    carries no covariance and the autopilot's biases stay inside it: those are zero here."""
    zero3 = np.zeros(3)
    return QuadEstimate(
        position_m=np.array(reading.position_enu_m, dtype=float),
        velocity_mps=np.array(reading.velocity_enu_mps, dtype=float),
        attitude_rad=reading.attitude_rad,
        rates_radps=np.array(reading.rates_radps, dtype=float),
        accel_bias_world_mps2=zero3,
        gyro_bias_radps=zero3,
        position_covariance_m2=np.zeros((3, 3)),
    )


class AutopilotQuadNode(QuadAgentNode):
    """One quadrotor's agent flying through its autopilot."""

    def __init__(
        self,
        vehicle_id: int,
        scenario: Scenario,
        config: AgentConfig,
        keys: Keys,
        params: AutopilotParams | None = None,
    ):
        super().__init__(vehicle_id, scenario, config, keys)
        lag_s = LINK_STATE_PERIOD_S + LINK_SETPOINT_PERIOD_S
        margin_m = self.avoid_params.separation_margin_m + 2 * config.flight.max_speed_mps * lag_s
        self.avoid_params = dataclasses.replace(self.avoid_params, separation_margin_m=margin_m)
        self.avoider.params = self.avoid_params
        self.autopilot = AutopilotStage(vehicle_id, params or AutopilotParams())
        self.reading: AutopilotReading | None = None
        self.vision: list[VisionFix] = []  # camera fixes for the autopilot, this tick

    def step(self, inbox: list[Any]) -> list[tuple[str, Any]]:
        """Handle everything that arrived; on a reading, run the tick and give the orders."""
        out: list[tuple[str, Any]] = []
        mode_before, visited_before = self.mission.mode, len(self.mission.visited)
        reading: AutopilotReading | None = None
        for message in inbox:
            match message:
                case AutopilotReading() if message.vehicle_id == self.vehicle_id:
                    reading = message
                case Intent():
                    self.neighbours.receive(message, self._now_s())
                case GoTo() | Hold() | Land() | FollowRoute() | Release() if (
                    message.vehicle_id == self.vehicle_id
                ):
                    if isinstance(message, RESUMING_COMMANDS):
                        self.autopilot.resume()
                    self._command(message)
                case BidRequest():
                    out.append(self._bid(message))
                case CameraFrame():
                    self.vision += vision_fixes(message, self.vehicle_id)
        if reading is not None:
            orders = self._autopilot_tick(reading)
            orders = dataclasses.replace(orders, vision=tuple(self.vision))
            self.vision = []
            changed = self.mission.mode != mode_before
            out += self.outbox.intent(reading.stamp_ns, changed, self._flying())
            out.append((self.keys.actuation(self.vehicle_id), orders))
        changed = self.mission.mode != mode_before or len(self.mission.visited) != visited_before
        stamp = self.estimation.last_stamp_ns
        return out + self.outbox.reports(
            stamp, changed, self.mission, self._flying(), self.path_m, self.diagnosis
        )

    def refused(self, action: Action) -> None:
        """The link could not carry out `action` (denied, or no ack): asked again later."""
        self.autopilot.refused(action, self._now_s())

    def _autopilot_tick(self, reading: AutopilotReading) -> AutopilotOrders:
        """Estimate (the autopilot's), track, avoid, and the orders for the autopilot."""
        self.ticks += 1
        last_ns, self.reading = self.estimation.last_stamp_ns, reading
        dt_s = (reading.stamp_ns - last_ns) / NS if last_ns is not None else 0.0
        dt_s = dt_s if 0.0 < dt_s < 1.0 else DEFAULT_DT_S
        self.estimation.last_stamp_ns = reading.stamp_ns
        previous = self._position()
        if reading.position_valid:
            self.estimate = estimate_of(reading)
            self.distance_m += math.dist(previous, self._position())
        if reading.battery_fraction is not None:
            self.battery_fraction = reading.battery_fraction
        if reading.armed and not reading.on_ground:
            self.airborne = True
        landing = self.mission.mode is Mode.LANDED
        setpoint = None
        if self.estimate is not None and self.autopilot.in_control and not landing:
            wanted = self._setpoint(self.estimate, dt_s)  # track and avoid; None: landed
            if wanted is not None:
                setpoint = Setpoint(wanted.position_m, wanted.velocity_mps, wanted.yaw_rad)
        wish = FlightWish(
            fly=self.airborne and not landing,
            land=landing,
            takeoff_z_m=self.config.flight.cruise_altitude_m,
            setpoint=setpoint,
        )
        critical_before = self.autopilot.fault is not None
        orders = self.autopilot.step(reading.stamp_ns / NS, reading, wish)
        self.diagnosis = self.autopilot.diagnosis
        if self.autopilot.fault is not None and not critical_before:
            self._carry_out(self.mission.on(Event.CRITICAL_FAULT))
        down = reading.on_ground and not reading.armed
        if landing and down and self.autopilot.phase is Phase.ON_GROUND:
            self.airborne = False  # landed and disarmed by the autopilot
        return orders

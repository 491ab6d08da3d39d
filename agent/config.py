"""The agent's parameters: the `[agent]` section of a scenario, with defaults and bounds."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from agent.avoidance import AvoidanceParams
from agent.control.pi import PIGains
from agent.guidance.pure_pursuit import PursuitParams
from agent.health.diagnosis import DiagnosisParams
from messages.scenario import Scenario, convert_section

Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]


class AvoidanceConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[agent.avoidance]`: collision avoidance between vehicles (DRCA on the carrot).

    method: "drca", or "none" (no DRCA, for comparison runs only: the last-resort brake still
        keeps a vehicle from driving into a neighbour, so a head-on encounter then stalls).
    share_rate_hz: how often this vehicle publishes its Intent for the others (and on every
        mode change); 10 Hz keeps a neighbour's data under 0.1 s old, well inside DRCA's
        stale_after_s, at 1/2 the traffic of every 20 Hz tick.
    neighbour_range_m: neighbours farther than this are not considered (3 m: DRCA's 3 s
        horizon at two vehicles' closing speed of 0.7 m/s is 2.1 m, plus margin).
    drca: the avoider's tuning (agent.avoidance.AvoidanceParams); its max_speed_mps is
        taken from [agent.pursuit] max_speed_mps. Ground robots keep a 0.10 m separation
        margin (not the point-mass 0.03 m): a differential drive reaches a moved carrot's
        direction only after turning, and the margin absorbs that lag; it stays under the
        rendezvous slots' 0.15 m gap (central.assignment.slots) so that neighbours on their
        slots are not in conflict.
    """

    method: Literal["drca", "none"] = "drca"
    share_rate_hz: Annotated[float, msgspec.Meta(gt=0, le=100)] = 10.0
    neighbour_range_m: Positive = 3.0
    drca: AvoidanceParams = AvoidanceParams(separation_margin_m=0.1)


class FlightConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[agent.flight]`: how a quadrotor flies its tasks (ground robots ignore it).

    cruise_altitude_m: height (m, world z) of take-off and of the legs when the target gives
        none; it must clear the vehicles' floor margin.
    max_speed_mps / max_climb_mps: speed along the 3D path, and its vertical part, limits.
    look_ahead_m: the 3D carrot's distance ahead of the closest path point.
    arrival_tolerance_m: a goal is reached within this 3D distance (estimate) at a speed
        below arrival_speed_mps.
    land_speed_mps: descent rate of a landing (below the model's touchdown speed).
    inflation_margin_m: clearance added to the rotor span when inflating buildings.
    voxel_m: the 3D planning map's cell; ceiling_m: planning stays below this height.
    floor_margin_m: planning stays this high above the ground (except take-off and landing).
    align_s: IMU samples averaged at rest before the first take-off (gyro bias, level).
    outer_every: the outer stages (track, avoid) run every so many ticks (control every tick).
    """

    cruise_altitude_m: Annotated[float, msgspec.Meta(gt=0, le=100)] = 2.0
    max_speed_mps: Annotated[float, msgspec.Meta(gt=0, le=10)] = 1.0
    max_climb_mps: Annotated[float, msgspec.Meta(gt=0, le=5)] = 0.5
    look_ahead_m: Annotated[float, msgspec.Meta(gt=0, le=5)] = 0.3
    arrival_tolerance_m: Annotated[float, msgspec.Meta(gt=0, le=2)] = 0.05
    arrival_speed_mps: Annotated[float, msgspec.Meta(gt=0, le=2)] = 0.1
    land_speed_mps: Annotated[float, msgspec.Meta(gt=0, le=2)] = 0.3
    inflation_margin_m: NonNegative = 0.25
    voxel_m: Annotated[float, msgspec.Meta(ge=0.05, le=2)] = 0.25
    ceiling_m: Annotated[float, msgspec.Meta(gt=0, le=200)] = 6.0
    floor_margin_m: NonNegative = 0.6
    align_s: Annotated[float, msgspec.Meta(ge=0, le=10)] = 0.5
    outer_every: Annotated[int, msgspec.Meta(ge=1, le=100)] = 2

    def __post_init__(self) -> None:
        if not self.floor_margin_m < self.cruise_altitude_m < self.ceiling_m:
            raise ValueError("need floor_margin_m < cruise_altitude_m < ceiling_m")


class AgentConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """pursuit: pure-pursuit look-ahead and speed limits. wheel_pi: PI gains of the wheel loops.
    inflation_margin_m: clearance added to the body radius when inflating obstacles.
    wheel_speed_std_radps / camera_std_m: the noise the estimator assumes.
    state_rate_hz: how often VehicleState is published (also on every mode change).
    link_timeout_s: failsafe: no sensor reading for this long (wall time) -> motors off.
    diagnosis: self-diagnosis thresholds and times (agent.health.diagnosis).
    avoidance: collision avoidance between vehicles (AvoidanceConfig).
    central_timeout_s: failsafe: central gone this long (sim time) -> finish the current
        target, then hold.
    flight: how quadrotors fly (FlightConfig).
    """

    pursuit: PursuitParams = PursuitParams()
    wheel_pi: PIGains = PIGains()
    inflation_margin_m: NonNegative = 0.11
    wheel_speed_std_radps: Positive = 0.1
    camera_std_m: Positive = 0.01
    state_rate_hz: Positive = 10.0
    central_timeout_s: Positive = 5.0
    link_timeout_s: Positive = 1.0
    diagnosis: DiagnosisParams = DiagnosisParams()
    avoidance: AvoidanceConfig = AvoidanceConfig()
    flight: FlightConfig = FlightConfig()


def agent_config(scenario: Scenario, text: str = "", source: str = "<scenario>") -> AgentConfig:
    """Decode the scenario's [agent] section; errors name the field."""
    return convert_section(scenario.agent, AgentConfig, text, source, "agent")

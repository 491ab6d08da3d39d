"""The agent's parameters: the `[agent]` section of a scenario, with defaults and bounds."""

from __future__ import annotations

from typing import Annotated

import msgspec

from agent.control.pi import PIGains
from agent.guidance.pure_pursuit import PursuitParams
from agent.health.diagnosis import DiagnosisParams
from messages.scenario import Scenario, convert_section

Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]


class AgentConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """pursuit: pure-pursuit look-ahead and speed limits. wheel_pi: PI gains of the wheel loops.
    inflation_margin_m: clearance added to the body radius when inflating obstacles.
    wheel_speed_std_radps / camera_std_m: the noise the estimator assumes.
    state_rate_hz: how often VehicleState is published (also on every mode change).
    link_timeout_s: failsafe: no sensor reading for this long (wall time) -> motors off.
    diagnosis: self-diagnosis thresholds and times (agent.health.diagnosis).
    central_timeout_s: failsafe: central gone this long (sim time) -> finish the current
        target, then hold.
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


def agent_config(scenario: Scenario, text: str = "", source: str = "<scenario>") -> AgentConfig:
    """Decode the scenario's [agent] section; errors name the field."""
    return convert_section(scenario.agent, AgentConfig, text, source, "agent")

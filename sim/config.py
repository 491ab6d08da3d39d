"""The simulator's parameters: the `[sim]` section of a scenario."""

from __future__ import annotations

from typing import Annotated

import msgspec

from messages.scenario import Scenario, convert_section

Positive = Annotated[float, msgspec.Meta(gt=0)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]


class SimConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """dt_s: one tick of sim time; physics_substeps: integration steps per tick.
    camera_*: the overhead camera (rate, noise per axis, chance that an object is missed, and
    latency: a frame is delivered that long after it is taken, stamped with its capture time).
    encoder_std_radps: wheel encoder noise. range_radius_m: the vehicles' range sensor (0: none).
    lockstep_timeout_s: wall time a lockstep tick waits for late agents before going on.
    central_timeout_s: wall time a lockstep tick waits for central's answer (its decisions)
        before going on; a central that is gone is not waited for.
    startup_timeout_s: real time: wall time to wait for every agent and central before the
        first tick (lockstep waits for them all).
    realtime_speed: sim seconds per wall second in real-time mode.
    actuation_timeout_s: a vehicle whose commands stop for this long stops its motors.
    """

    dt_s: Positive = 0.05
    physics_substeps: Annotated[int, msgspec.Meta(ge=1, le=100)] = 4
    camera_rate_hz: Positive = 10.0
    camera_std_m: Annotated[float, msgspec.Meta(ge=0)] = 0.01
    camera_dropout: Probability = 0.02
    camera_latency_s: Annotated[float, msgspec.Meta(ge=0, le=5)] = 0.0
    encoder_std_radps: Annotated[float, msgspec.Meta(ge=0)] = 0.05
    range_radius_m: Annotated[float, msgspec.Meta(ge=0)] = 1.0
    lockstep_timeout_s: Positive = 2.0
    central_timeout_s: Positive = 10.0
    startup_timeout_s: Positive = 60.0
    realtime_speed: Positive = 1.0
    actuation_timeout_s: Positive = 0.5


def sim_config(scenario: Scenario, text: str = "", source: str = "<scenario>") -> SimConfig:
    """Decode the scenario's [sim] section; errors name the field."""
    return convert_section(scenario.sim, SimConfig, text, source, "sim")

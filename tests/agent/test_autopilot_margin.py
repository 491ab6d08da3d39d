"""The quadrotor on an autopilot keeps a wider berth than on the low-level link: its avoider's
separation margin grows by 2 v_max times the link's lag (agent/autopilot_node.py), and that lag
is the one the MAVLink link really has (the rates agent/links/mavlink.py asks and streams)."""

from __future__ import annotations

import inspect
import os
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from agent.autopilot_node import (  # noqa: E402
    LINK_SETPOINT_PERIOD_S,
    LINK_STATE_PERIOD_S,
    AutopilotQuadNode,
)
from agent.config import agent_config  # noqa: E402
from agent.links.mavlink import MESSAGE_RATES_HZ, MavlinkLink  # noqa: E402
from agent.quad_node import QuadAgentNode  # noqa: E402
from messages.keys import Keys  # noqa: E402
from messages.scenario import load_scenario  # noqa: E402

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"


def test_the_lag_is_the_links_own() -> None:
    local_position = mavutil.mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert LINK_STATE_PERIOD_S == pytest.approx(1.0 / MESSAGE_RATES_HZ[local_position])
    setpoint_hz = inspect.signature(MavlinkLink).parameters["setpoint_rate_hz"].default
    assert LINK_SETPOINT_PERIOD_S == pytest.approx(1.0 / setpoint_hz)


def test_the_margin_grows_by_two_top_speeds_times_the_lag() -> None:
    scenario, text = load_scenario(CITY3D)
    config = agent_config(scenario, text)
    low = QuadAgentNode(1, scenario, config, Keys("t"))
    onboard = AutopilotQuadNode(1, scenario, config, Keys("t"))
    lag_s = 1.0 / 30.0 + 1.0 / 20.0  # 30 Hz state, 20 Hz setpoints
    grown = onboard.avoid_params.separation_margin_m - low.avoid_params.separation_margin_m
    assert grown == pytest.approx(2 * config.flight.max_speed_mps * lag_s)
    assert onboard.avoider.params.separation_margin_m == onboard.avoid_params.separation_margin_m

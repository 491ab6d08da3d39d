"""The agent node of a vehicle, by its kind: a ground robot's or a quadrotor's."""

from __future__ import annotations

from agent.config import AgentConfig
from agent.node import AgentNode
from agent.quad_node import QuadAgentNode
from messages.keys import Keys
from messages.scenario import Scenario, find_vehicle


def make_agent(
    vehicle_id: int, scenario: Scenario, config: AgentConfig, keys: Keys
) -> AgentNode | QuadAgentNode:
    """AgentNode for a ground robot, QuadAgentNode for a quadrotor (same step interface)."""
    if find_vehicle(scenario, vehicle_id).kind == "quadrotor":
        return QuadAgentNode(vehicle_id, scenario, config, keys)
    return AgentNode(vehicle_id, scenario, config, keys)

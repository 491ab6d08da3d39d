"""The agent node of a vehicle, by its kind: a ground robot's or a quadrotor's.

Each kind's node is imported only when a vehicle of that kind is made: a ground robot's agent
never loads the flight stack (3D planner, cascade, quadrotor estimator) and a quadrotor's never
loads the wheel stack, which shortens every agent's start (tests/bench/bench_footprint.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agent.config import AgentConfig
from messages.keys import Keys
from messages.scenario import Scenario, find_vehicle

if TYPE_CHECKING:
    from agent.node import AgentNode
    from agent.quad_node import QuadAgentNode


def make_agent(
    vehicle_id: int, scenario: Scenario, config: AgentConfig, keys: Keys
) -> AgentNode | QuadAgentNode:
    """AgentNode for a ground robot, QuadAgentNode for a quadrotor (same step interface)."""
    if find_vehicle(scenario, vehicle_id).kind == "quadrotor":
        from agent.quad_node import QuadAgentNode

        return QuadAgentNode(vehicle_id, scenario, config, keys)
    from agent.node import AgentNode

    return AgentNode(vehicle_id, scenario, config, keys)

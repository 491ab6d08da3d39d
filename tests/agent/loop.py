"""One agent node and the sim node stepped together in one process, for tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from agent.config import agent_config
from agent.node import AgentNode
from messages.keys import Keys
from messages.scenario import Scenario
from messages.sim import Actuation, CameraFrame, Sensors
from messages.vehicle import VehicleState
from sim.config import sim_config
from sim.node import SimNode

KEYS = Keys("t")


class Loop:
    """One agent and the sim, stepped together tick by tick."""

    def __init__(self, scenario: Scenario, seed: int = 1) -> None:
        self.sim = SimNode(scenario, sim_config(scenario), KEYS, np.random.default_rng(seed))
        self.agent = AgentNode(1, scenario, agent_config(scenario), KEYS)
        self.extra: list[Any] = []
        self.states: list[VehicleState] = []

    def step(self) -> list[tuple[str, Any]]:
        inbox = [m for _, m in self.sim.outputs() if isinstance(m, Sensors | CameraFrame)]
        out = self.agent.step(self.extra + inbox)
        self.extra = []
        self.states += [m for _, m in out if isinstance(m, VehicleState)]
        self.sim.advance({m.vehicle_id: m for _, m in out if isinstance(m, Actuation)})
        return out

    def run_until(self, done: Any, max_s: float) -> None:
        while self.sim.time_s < max_s and not done():
            self.step()

    def true_xy(self) -> tuple[float, float]:
        state = self.sim.vehicles[1].state
        return state.x_m, state.y_m

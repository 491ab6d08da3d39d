"""A whole swarm in one process: the sim, central and every agent node, no transport.

The same nodes as the multi-process run, wired by message type instead of Zenoh, with central's
clock driven by sim time. Deterministic for a seed; used by tests and for large swarms.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agent.config import agent_config
from agent.factory import make_agent
from agent.planning.fence import fenced_grid
from agent.planning.grid import scenario_grid
from central.assignment.slots import slot_spacing_m
from central.config import central_config
from central.costs import PlannerCosts
from central.follow_policy import follow_policy
from central.node import CentralNode
from central.patrols import surveillance_policy
from messages.central import Assignment, BidRequest
from messages.command import Follow, FollowRoute, GoTo, Hold, Land, Patrol, Release
from messages.fence import Geofence
from messages.keys import Keys
from messages.scenario import Scenario, largest_body_radius_m
from messages.sightings import Sightings
from messages.sim import Actuation, CameraFrame, Sensors, Truth
from messages.vehicle import Bid, Health, Intent, PathPlan, VehicleState
from sim.config import sim_config
from sim.monitor import RunMonitor
from sim.node import SimNode


class BatchRun:
    """Steps every node of a scenario in one loop, delivering each message where Zenoh would."""

    def __init__(self, scenario: Scenario, seed: int | None = None) -> None:
        keys = Keys("batch")
        rng = np.random.default_rng(scenario.seed if seed is None else seed)
        self.sim = SimNode(scenario, sim_config(scenario), keys, rng, free_seed=seed)
        config = agent_config(scenario)
        inflation_m = scenario.vehicle.body_radius_m + config.inflation_margin_m
        costs = PlannerCosts(
            fenced_grid(scenario_grid(scenario.map, inflation_m), scenario.geofence, inflation_m)
        )
        central = central_config(scenario)
        self.central = CentralNode(
            central,
            keys,
            scenario.targets,
            {v.id: v.priority for v in scenario.vehicles},
            costs.between,
            slot_spacing_m=slot_spacing_m(largest_body_radius_m(scenario)),
            is_free=costs.is_free,
            approach=costs.approach_point,
            follow=follow_policy(scenario, central_config(scenario).reaction, costs.grid),
            surveillance=surveillance_policy(central, costs),
            map_size_m=(scenario.map.width_m, scenario.map.height_m),
        )
        self.agents = {v.id: make_agent(v.id, scenario, config, keys) for v in scenario.vehicles}
        self.monitor = RunMonitor(scenario)
        self.inboxes: dict[int, list[Any]] = {vid: [] for vid in self.agents}
        self.actuations: dict[int, Actuation] = {}
        for vehicle_id in self.agents:
            self.central.on_alive(vehicle_id, True)

    def step(self) -> None:
        """One tick: sim outputs, every agent steps, central reacts, physics advances."""
        self._deliver(self.sim.outputs())
        for vehicle_id, agent in self.agents.items():
            inbox, self.inboxes[vehicle_id] = self.inboxes[vehicle_id], []
            self._deliver(agent.step(inbox))
        self._deliver(self.central.tick(self.sim.time_s))
        self.sim.advance(self.actuations)
        self.actuations = {}

    def run(self, time_limit_s: float | None = None) -> RunMonitor:
        """Step until every target is reached or the time limit (sim time) passes."""
        limit = self.sim.scenario.success.time_limit_s if time_limit_s is None else time_limit_s
        while self.sim.time_s < limit and not self.monitor.complete:
            self.step()
        return self.monitor

    def _deliver(self, out: list[tuple[str, Any]]) -> None:
        now_s = self.sim.time_s
        for _key, message in out:
            match message:
                case Sensors():
                    self.inboxes[message.vehicle_id].append(message)
                case CameraFrame() | BidRequest():
                    for inbox in self.inboxes.values():
                        inbox.append(message)
                    if isinstance(message, CameraFrame):
                        self._deliver(self.central.handle(now_s, message))
                case GoTo() | Hold() | Land() | FollowRoute() | Release() | Follow() | Patrol():
                    self.inboxes[message.vehicle_id].append(message)
                    self.monitor.feed(message)  # as the launcher's monitor hears command_all
                case Actuation():
                    self.actuations[message.vehicle_id] = message
                case Intent():
                    for vehicle_id, inbox in self.inboxes.items():
                        if vehicle_id != message.vehicle_id:
                            inbox.append(message)
                case VehicleState():
                    self.monitor.feed(message)
                    self._deliver(self.central.handle(now_s, message))
                case Bid() | Sightings():
                    self._deliver(self.central.handle(now_s, message))
                case Health():
                    self.monitor.feed(message)
                    self._deliver(self.central.handle(now_s, message))
                case Geofence():
                    for inbox in self.inboxes.values():
                        inbox.append(message)
                    self.sim.fence.replace(message.version, message.fence)  # as the sim hears it
                case Truth() | Assignment() | PathPlan():
                    self.monitor.feed(message)

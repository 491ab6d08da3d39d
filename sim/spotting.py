"""Success of a surveillance scenario, from the sim's truth: every free agent spotted.

With `[central] surveillance` on and `[[free_agents]]` in the scenario, a run is complete only
when every free agent has been spotted (its Truth.free_agents `spotted` flag: some vehicle's
detection sensor reported it, as the sim judged it) before the time limit; fixed targets, if
any, must still be reached as well. Otherwise nothing changes. Used by the sim's Referee
(sim/verdict.py) and `swarm up`'s monitor (sim/monitor.py). Pure: Truth in, times out.
"""

from __future__ import annotations

from messages.scenario import Scenario
from messages.sim import Truth

NS = 1e9


class SpottingJudge:
    """spotted_s: free agent id -> the sim time (s) of the first Truth that had it spotted."""

    def __init__(self, scenario: Scenario) -> None:
        surveillance = bool(scenario.central.get("surveillance", False))
        self.required = {a.id for a in scenario.free_agents} if surveillance else set()
        self.spotted_s: dict[str, float] = {}

    def observe(self, truth: Truth) -> None:
        for agent in truth.free_agents:
            if agent.spotted:
                self.spotted_s.setdefault(agent.agent_id, truth.sim_time_ns / NS)

    @property
    def complete(self) -> bool:
        return self.required <= set(self.spotted_s)

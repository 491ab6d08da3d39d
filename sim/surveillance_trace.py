"""What `swarm plot` draws of surveillance and following (issue 12): the zones central sent
(each unit's newest Patrol, or a follower's keep-in), the free agents' true tracks, and when
each vehicle followed which of them (its states' mode "following").

Fed by the run's monitor (sim/monitor.py) with what it hears on the bus and the sim's truth;
`trace()` is merged into trace.json. Pure: messages in, plain data out.
"""

from __future__ import annotations

from typing import Any

from messages.command import Follow, Patrol
from messages.sim import Truth
from messages.vehicle import Mode, VehicleState

NS = 1_000_000_000


class SurveillanceTrace:
    def __init__(self) -> None:
        # vehicle -> its zone: {"t_s", "rows", "cols", "cell_m", "runs"} (the newest sent)
        self.zones: dict[int, dict[str, Any]] = {}
        self.free_xy: dict[str, list[tuple[float, float, float]]] = {}  # id -> [(t_s, x, y)]
        # vehicle -> [[t_start_s, t_end_s, target id]]: the stretches it reported following
        self.following: dict[int, list[list[Any]]] = {}

    def on_command(self, command: Patrol | Follow) -> None:
        zone = command if isinstance(command, Patrol) else command.keep_in
        if zone is None:  # a Follow of mode (a): the unit left the pool, and its zone went
            self.zones.pop(command.vehicle_id, None)
            return
        self.zones[command.vehicle_id] = {
            "t_s": command.header.stamp_ns / NS,
            "rows": zone.rows,
            "cols": zone.cols,
            "cell_m": zone.cell_m,
            "runs": list(zone.zone_runs),
        }

    def on_truth(self, truth: Truth) -> None:
        t_s = truth.sim_time_ns / NS
        for agent in truth.free_agents:
            if agent.appeared:
                self.free_xy.setdefault(agent.agent_id, []).append((t_s, agent.x_m, agent.y_m))

    def on_state(self, state: VehicleState) -> None:
        t_s = state.header.stamp_ns / NS
        stretches = self.following.setdefault(state.vehicle_id, [])
        if state.mode != Mode.FOLLOWING:
            return
        last = stretches[-1] if stretches else None
        if last is not None and last[2] == state.task_id and t_s - last[1] <= 1.0:
            last[1] = t_s  # the same stretch goes on (states come at 10 Hz or faster)
        else:
            stretches.append([t_s, t_s, state.task_id])

    def trace(self) -> dict[str, Any]:
        return {
            "zones": {str(v): zone for v, zone in sorted(self.zones.items())},
            "free_agents": {a: [list(p) for p in xy] for a, xy in sorted(self.free_xy.items())},
            "following": {str(v): s for v, s in sorted(self.following.items()) if s},
        }

"""What `swarm up` does when one of its children dies: restart it, carry on, or end the run.

The policy is pure (no processes, no clock): `SupervisionPolicy.decide(name, restarts)` says
what to do with a child that exited on its own, and `TelemetryGap` measures, from the times the
launcher gives it, how long the vehicles' telemetry stopped around a restart.

- router: restarted on the same endpoint (the clients reconnect by themselves: their
  `connect/retry` in messages/transport.py), at most `max_restarts` times;
- central: restarted with the same arguments (its journal, when it has one, lets it carry on),
  at most `max_restarts` times;
- sim: never restarted: the world's state (true poses, targets found, faults in force, the
  random streams) lives only in its memory and a new sim would start the scenario again from
  t = 0 under agents that have moved on. The run ends with that reason and a nonzero exit.
- agent: a vehicle lost, as a fault (the fleet reassigns its targets): not restarted, and the
  run carries on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

DEFAULT_MAX_RESTARTS = 3  # per child; a child that dies more often than this is not transient


class Action(Enum):
    RESTART = "restart"
    CARRY_ON = "carry on"  # an agent: a vehicle lost, the fleet handles it
    END = "end"


@dataclass(frozen=True)
class Decision:
    action: Action
    reason: str


def role_of(name: str) -> str:
    """The role of a child from its name: router, central, sim or agent (agent7 -> agent)."""
    return "agent" if name.startswith("agent") else name


@dataclass(frozen=True)
class SupervisionPolicy:
    max_restarts: int = DEFAULT_MAX_RESTARTS

    def decide(self, name: str, exit_code: int | None, restarts: int) -> Decision:
        """What to do with child `name` that exited with `exit_code` (negative: killed by that
        signal) after being restarted `restarts` times already."""
        how = _how(exit_code)
        role = role_of(name)
        if role == "agent":
            return Decision(Action.CARRY_ON, f"{name} {how}: its vehicle is lost, not restarted")
        if role == "record":
            return Decision(Action.CARRY_ON, f"the recorder {how}: the recording ends there")
        if role == "sim":
            return Decision(
                Action.END,
                f"the sim {how}: the world's state was only in its memory and cannot be "
                "restored, so the run ends",
            )
        if restarts >= self.max_restarts:
            return Decision(
                Action.END, f"{name} {how} again after {restarts} restarts: the run ends"
            )
        return Decision(
            Action.RESTART, f"{name} {how}: restarting it ({restarts + 1}/{self.max_restarts})"
        )


def _how(exit_code: int | None) -> str:
    if exit_code is None:
        return "stopped"
    if exit_code < 0:
        return f"was killed by signal {-exit_code}"
    return f"exited with code {exit_code}"


@dataclass
class Restart:
    """One restart: which child, why, when (wall s since the run began, and sim s), and the
    gap in vehicle telemetry around it (wall s; None until telemetry resumes)."""

    name: str
    reason: str
    wall_s: float
    sim_time_s: float
    telemetry_gap_s: float | None = None


@dataclass
class TelemetryGap:
    """The longest silence of the vehicles' telemetry (VehicleState) around each restart:
    from the last state received before the child died to the first one after."""

    last_state_wall_s: float | None = None
    open_restarts: list[Restart] = field(default_factory=list)
    gap_before_s: dict[int, float] = field(default_factory=dict)

    def on_death(self, restart: Restart) -> None:
        """A child died (and is being restarted): its gap starts at the last state seen."""
        self.open_restarts.append(restart)
        self.gap_before_s[id(restart)] = (
            restart.wall_s if self.last_state_wall_s is None else self.last_state_wall_s
        )

    def on_state(self, wall_s: float) -> list[Restart]:
        """A vehicle state arrived at wall_s: the restarts whose gap it closes."""
        self.last_state_wall_s = wall_s
        closed = [r for r in self.open_restarts if wall_s > r.wall_s]
        for restart in closed:
            restart.telemetry_gap_s = wall_s - self.gap_before_s.pop(id(restart))
            self.open_restarts.remove(restart)
        return closed

"""Central's parameters: the `[central]` section of a scenario."""

from __future__ import annotations

from typing import Annotated

import msgspec

from messages.central import CoordinationMode, ObjectiveName, ReactionName
from messages.scenario import Scenario, convert_section

Positive = Annotated[float, msgspec.Meta(gt=0)]


class CentralConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """bid_deadline_s: wall time a bidding round waits for the free units' bids.
    command_retry_s: wall time after which an unacknowledged command is sent again.
    rendezvous_margin_s: added to a rendezvous time for the commands to reach the units.
    state_timeout_s: a vehicle silent that long in sim time (no VehicleState while the
        others' go on) loses its tasks.
    restart_settle_s: after a restart from the journal, how long (central's clock: sim time
        in lockstep) central waits for its vehicles' liveliness and states before it
        allocates; the vehicles still missing then lose their targets.
    stall_s: a unit whose remaining path to its target has not come down by
        stall_progress_m for that long (the unit's own clock: its states' stamps, sim time when
        simulated, real time or not) gives the target up (central/stall.py):
        3 x the agents' deadlock time (`[agent.avoidance] stuck_after_s` 4 s: the deadlock is
        seen, the tie-break gives way, the way is driven) before a target is put up again.
    mode: the coordination mode at start (see messages.central.CoordinationMode).
    objective: for auction and routes, "minsum" (energy) or "minmax" (time).
    return_to_base: routes are closed tours; each unit flies home after its last target and
        lands there (central/homing.py).
    reaction: what central does when a free agent's track is confirmed (issue 12, paper
        II.C.4): "closest" sends the idle ground unit closest to it by path a Follow
        (central/follow_policy.py); "zones" (needs surveillance) keeps the zones fixed and
        sends the owner of the zone the target is in, handing the target over at each zone
        border; "none" leaves free agents alone.
    surveillance: the units with no task divide the free area and patrol their zones
        (central/surveillance/policy.py); the division is redone when one leaves or joins.
    """

    bid_deadline_s: Positive = 2.0
    command_retry_s: Positive = 1.0
    rendezvous_margin_s: Annotated[float, msgspec.Meta(ge=0)] = 1.0
    state_timeout_s: Positive = 5.0
    restart_settle_s: Positive = 2.0
    stall_s: Positive = 12.0
    stall_progress_m: Positive = 0.1
    mode: CoordinationMode = "auto"
    objective: ObjectiveName = "minsum"
    return_to_base: bool = False
    reaction: ReactionName = "closest"
    surveillance: bool = False

    def __post_init__(self) -> None:
        if self.reaction == "zones" and not self.surveillance:
            raise ValueError(
                'reaction = "zones" needs surveillance = true (the zones are its divisions)'
            )


def central_config(scenario: Scenario, text: str = "", source: str = "<scenario>") -> CentralConfig:
    """Decode the scenario's [central] section; errors name the field."""
    return convert_section(scenario.central, CentralConfig, text, source, "central")

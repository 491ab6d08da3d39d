"""The key expressions of zenswarm, by name: the keys only.

What travels on each key (message type, QoS, which role publishes, which roles read) is the
one topic table, messages/topics.py, from which the shell declares and the router's access
control is generated. A fleet name separates swarms that share a router: everything lives
under `zs/{fleet}/`.
"""

from __future__ import annotations

from dataclasses import dataclass

ROLES = ("router", "sim", "central", "agent", "operator")  # "operator": CLIs and `swarm up`


@dataclass(frozen=True)
class Keys:
    """The key expressions of one fleet. Wildcard patterns end in `_all`."""

    fleet: str

    def __post_init__(self) -> None:
        if (
            not self.fleet
            or any(c in self.fleet for c in "/*$?#")
            or self.fleet.strip() != self.fleet
        ):
            raise ValueError(
                f"fleet name {self.fleet!r} must be non-empty, without / * $ ? # or spaces"
            )

    @property
    def root(self) -> str:
        return f"zs/{self.fleet}"

    # sim -> all
    @property
    def clock(self) -> str:
        return f"{self.root}/clock"

    @property
    def camera(self) -> str:
        return f"{self.root}/camera/fixes"

    @property
    def truth(self) -> str:
        return f"{self.root}/sim/truth"

    @property
    def scenario(self) -> str:
        """Queryable of the sim: the scenario's TOML text, for processes started without a file."""
        return f"{self.root}/sim/scenario"

    @property
    def faults(self) -> str:
        """Operator -> sim: InjectFault. Queryable of the sim (suffix /list): FaultList."""
        return f"{self.root}/sim/faults"

    @property
    def tick_barrier(self) -> str:
        """Sim -> central, lockstep: TickBarrier (every live agent answered the tick)."""
        return f"{self.root}/sim/barrier"

    @property
    def central_tick(self) -> str:
        """Central -> sim, lockstep: TickAnswer (central has handled the tick)."""
        return f"{self.root}/central/tick"

    # sim <-> agent
    def sensors(self, vehicle_id: int) -> str:
        return f"{self.root}/sim/{vehicle_id}/sensors"

    def actuation(self, vehicle_id: int) -> str:
        return f"{self.root}/sim/{vehicle_id}/actuation"

    @property
    def actuation_all(self) -> str:
        return f"{self.root}/sim/*/actuation"

    # agent -> all
    def state(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/state"

    @property
    def state_all(self) -> str:
        return f"{self.root}/vehicle/*/state"

    def intent(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/intent"

    @property
    def intent_all(self) -> str:
        return f"{self.root}/vehicle/*/intent"

    def health(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/health"

    @property
    def health_all(self) -> str:
        return f"{self.root}/vehicle/*/health"

    def path(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/path"

    @property
    def path_all(self) -> str:
        return f"{self.root}/vehicle/*/path"

    def bid(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/bid"

    @property
    def bid_all(self) -> str:
        return f"{self.root}/vehicle/*/bid"

    def sightings(self, vehicle_id: int) -> str:
        """Agent -> central: Sightings (what its detection sensor saw of the free agents)."""
        return f"{self.root}/vehicle/{vehicle_id}/sightings"

    @property
    def sightings_all(self) -> str:
        return f"{self.root}/vehicle/*/sightings"

    # central, operator -> agent
    def command(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/command"

    @property
    def command_all(self) -> str:
        return f"{self.root}/vehicle/*/command"

    # operator -> agent: `swarm drive`'s manual setpoints
    def manual(self, vehicle_id: int) -> str:
        return f"{self.root}/vehicle/{vehicle_id}/manual"

    # central -> all
    @property
    def bid_request(self) -> str:
        return f"{self.root}/central/bid_request"

    @property
    def assignment(self) -> str:
        return f"{self.root}/central/assignment"

    @property
    def central_command(self) -> str:
        """Operator -> central: SetMode."""
        return f"{self.root}/central/command"

    @property
    def central_targets(self) -> str:
        """Operator -> central: AddTarget."""
        return f"{self.root}/central/targets"

    @property
    def central_remove_target(self) -> str:
        """Operator -> central: RemoveTarget."""
        return f"{self.root}/central/targets/remove"

    @property
    def central_orders(self) -> str:
        """Operator -> central: VehicleOrder (hold, land, resume, release)."""
        return f"{self.root}/central/orders"

    @property
    def central_fence(self) -> str:
        """Operator -> central: SetGeofence (`swarm fence`)."""
        return f"{self.root}/central/fence"

    @property
    def geofence(self) -> str:
        """Central -> every agent: the Geofence in force, with its version."""
        return f"{self.root}/central/geofence"

    @property
    def central_status(self) -> str:
        """Queryable of central: a CentralStatus."""
        return f"{self.root}/central/status"

    # presence and diagnostics
    def alive(self, role: str, process_id: str | int) -> str:
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; one of {ROLES}")
        return f"{self.root}/alive/{role}/{process_id}"

    def alive_all(self, role: str = "*") -> str:
        return f"{self.root}/alive/{role}/*"

    def diag(self, role: str, process_id: str | int) -> str:
        """Queryable of every process: its Diagnostics."""
        return f"{self.root}/diag/{role}/{process_id}"

    @property
    def diag_all(self) -> str:
        return f"{self.root}/diag/**"


def id_from_key(key: str, position: int) -> str:
    """The chunk at `position` of a key expression (negative counts from the end)."""
    return key.split("/")[position]

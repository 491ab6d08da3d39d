"""Central's health policy (paper V): what a vehicle's health, silence or loss does to its work.

A degraded unit keeps its tasks but is used only when no healthy one can do a new task
(central/decide.py); a critical one loses its tasks to the others and is landed; a vehicle
whose liveliness token goes, or that sends no state for `state_timeout_s` of sim time while
the others' states go on, loses its tasks. The operator is told each time (Board.warn), and
when a vehicle first reports `geofence_breach` (outside the keep-in: it keeps its tasks and
comes back by itself), with where it said it was.
No transport, no clock.
"""

from __future__ import annotations

from central.commands import Commands, Out
from central.registry import Board, TargetRecord, TargetStatus, VehicleRecord
from messages.command import Land
from messages.fence import GEOFENCE_BREACH
from messages.vehicle import Health, HealthLevel


class HealthPolicy:
    def __init__(self, board: Board, commands: Commands, state_timeout_s: float) -> None:
        self.board, self.commands, self.state_timeout_s = board, commands, state_timeout_s

    def lose(self, record: VehicleRecord, why: str) -> None:
        """Take a vehicle's targets back for the others. It is revoked: before it may take new
        work it must acknowledge a Release (sent once it is heard again), so that it never
        acts on its old plan after a freeze or a partition."""
        board = self.board
        board.dirty = True
        if record.plan:
            board.warn(f"vehicle {record.vehicle_id}: {why}; targets {record.plan} reassigned")
            record.revoked, record.revoke_id = True, None
        for target_id in record.plan:
            target = board.targets[target_id]
            if target.units > 1:
                self.release_rendezvous(target)
            else:
                target.status, target.vehicle_ids = TargetStatus.PENDING, []
        record.plan = []

    def release_rendezvous(self, target: TargetRecord) -> None:
        for vehicle_id in target.vehicle_ids:
            vehicle = self.board.vehicles[vehicle_id]
            if target.target_id in vehicle.plan:
                vehicle.plan.remove(target.target_id)
        target.status, target.vehicle_ids, target.arrive_at_ns = TargetStatus.PENDING, [], {}
        target.arrived_ns, target.slots_xy = {}, {}

    def on_health(self, now_s: float, health: Health) -> Out:
        """Escalation: degraded units get a lower priority; a critical one loses its tasks to
        the others and is landed, and the operator is told."""
        record = self.board.vehicle(health.vehicle_id)
        before, codes_before = record.health, record.fault_codes
        record.health, record.fault_codes = health.level, health.fault_codes
        if GEOFENCE_BREACH in health.fault_codes and GEOFENCE_BREACH not in codes_before:
            self.board.warn(self.breach(record))
        if health.level == before:
            return []
        detail = f": {health.detail}" if health.detail else ""
        self.board.warn(
            f"vehicle {health.vehicle_id} is {health.level.value} "
            f"({', '.join(health.fault_codes) or 'no fault'}){detail}"
        )
        self.board.dirty = True
        if health.level != HealthLevel.CRITICAL:
            return []
        self.lose(record, "critical health")
        return self.commands.order(now_s, record, Land)

    @staticmethod
    def breach(record: VehicleRecord) -> str:
        """The operator's warning for a vehicle that reports itself outside the keep-in."""
        state = record.state
        at = f" at ({state.x_m:.2f}, {state.y_m:.2f})" if state is not None else ""
        return f"geofence breach by vehicle {record.vehicle_id}{at}: it comes back inside"

    def check_silence(self) -> None:
        """A live vehicle with no state for state_timeout_s (sim time) loses its tasks; one
        heard again is counted back in."""
        board = self.board
        for record in board.vehicles.values():
            quiet = (board.sim_ns - record.last_state_ns) / 1e9 > self.state_timeout_s
            if record.alive and record.state is not None and quiet and not record.silent:
                record.silent = True
                self.lose(record, f"no state for {self.state_timeout_s:.0f} s")
            elif record.silent and not quiet:
                record.silent = False
                board.dirty = True

"""Injected faults: what is in force for which vehicle at which sim time."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from messages.scenario import FaultSpec


@dataclass
class FaultSchedule:
    """The scenario's faults plus those injected at run time; instantaneous ones fire once."""

    faults: list[FaultSpec] = field(default_factory=list)
    _fired: set[int] = field(default_factory=set)

    def add(self, fault: FaultSpec, now_s: float, relative: bool) -> FaultSpec:
        if relative:
            fault = msgspec.structs.replace(fault, at_s=now_s + fault.at_s)
        self.faults.append(fault)
        return fault

    def active(self, vehicle_id: int, now_s: float, kind: str) -> list[FaultSpec]:
        return [
            f for f in self.faults if f.vehicle == vehicle_id and f.kind == kind and f.active(now_s)
        ]

    def any_active(self, vehicle_id: int, now_s: float, kind: str) -> FaultSpec | None:
        found = self.active(vehicle_id, now_s, kind)
        return found[0] if found else None

    def fire_once(self, now_s: float, kind: str) -> list[FaultSpec]:
        """Faults of `kind` whose time has come and that have not fired yet (kidnaps, kills)."""
        due = []
        for index, fault in enumerate(self.faults):
            if fault.kind == kind and now_s >= fault.at_s and index not in self._fired:
                self._fired.add(index)
                due.append(fault)
        return due

"""An agent's acknowledgement of central's run-time Geofence (`swarm fence`): the version it
applied, carried in every VehicleState it publishes (central's status lists it per vehicle)."""

from __future__ import annotations

from typing import Any

import msgspec

from messages.vehicle import VehicleState


def acknowledging(out: list[tuple[str, Any]], version: int) -> list[tuple[str, Any]]:
    """The reports with every VehicleState carrying the Geofence version applied (central's
    acknowledgement of a run-time fence; 0: none applied, nothing to change)."""
    if not version:
        return out
    replace = msgspec.structs.replace
    return [
        (key, replace(m, fence_version=version) if isinstance(m, VehicleState) else m)
        for key, m in out
    ]

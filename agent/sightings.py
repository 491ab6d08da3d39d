"""What an agent forwards of its detection sensor (issue 12): the sightings the sim put in
each of its readings, one Sightings message per reading that has any, for central's tracking.
Pure: no transport (the shell publishes what the step returns)."""

from __future__ import annotations

from collections.abc import Iterable

from messages.header import Stamper
from messages.keys import Keys
from messages.sightings import Sightings
from messages.sim import Sensors


def forward_sightings(
    stamper: Stamper, keys: Keys, vehicle_id: int, readings: Iterable[Sensors | None]
) -> list[tuple[str, Sightings]]:
    """(key, Sightings) for every reading of `vehicle_id` with sightings, in order, each
    stamped with its reading's time."""
    key = keys.sightings(vehicle_id)
    return [
        (
            key,
            Sightings(
                header=stamper.header(key, reading.header.stamp_ns),
                vehicle_id=vehicle_id,
                sightings=reading.sightings,
            ),
        )
        for reading in readings
        if reading is not None and reading.sightings
    ]

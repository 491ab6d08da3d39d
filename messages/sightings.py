"""What the vehicles' detection sensors saw of the free agents (issue 12), and their truth.

The sim puts a vehicle's sightings in its Sensors (`Sensors.sightings`); the vehicle's agent
forwards them on the bus (`Sightings`, vehicle/{vid}/sightings) for central's tracking. Frame:
the world frame (x east, y north, m; yaw counter-clockwise from +x, rad).
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from messages.bounds import FiniteFloat, Metres, Name, NonNegativeFinite, StampNs, VehicleId
from messages.header import Header

MAX_SIGHTINGS = 256  # per message: far above the free agents a scenario has (a forged one is cut)


class TargetSighting(msgspec.Struct, frozen=True, kw_only=True):
    """One detection of a free agent by one vehicle's sensor.

    target_id: the free agent's id ("" when the sensor cannot tell them apart: report_ids off).
    x_m, y_m: its measured position (world, m), with Gaussian noise of noise_std_m per axis.
    stamp_ns: when it was seen (sim time).
    """

    target_id: Name
    x_m: Metres
    y_m: Metres
    stamp_ns: StampNs
    noise_std_m: NonNegativeFinite


SightingList = Annotated[tuple[TargetSighting, ...], msgspec.Meta(max_length=MAX_SIGHTINGS)]


class Sightings(msgspec.Struct, frozen=True, kw_only=True):
    """Agent -> central: what vehicle_id's detection sensor saw in one reading (one message per
    reading with at least one sighting), oldest first."""

    header: Header
    vehicle_id: VehicleId
    sightings: SightingList = ()


class TrueFreeAgent(msgspec.Struct, frozen=True, kw_only=True):
    """A free agent's true pose and speed (ground truth; agents never read it).

    appeared: its appear_at_s has come (it is in the world and moves); spotted: some vehicle's
    detection sensor has reported it at least once (from then on the camera shows it too).
    """

    agent_id: Name
    x_m: Metres
    y_m: Metres
    yaw_rad: FiniteFloat
    speed_mps: FiniteFloat
    appeared: bool
    spotted: bool

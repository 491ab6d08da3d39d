"""Routes that come home: closed tours for central's allocation, and landing at base.

With `[central] return_to_base = true` every unit's home is where central first saw it (its
launch point). Allocation then plans closed tours: each unit's route length includes the way
from its last target back home (central's own path lengths, like its target-to-target ones),
and central appends the home as the final stop of every route it sends (a stop that is not a
target). When the unit reports that stop reached, central commands it to land. A unit whose
route is taken away flies home.

A home stop's id names the unit and the command that carried it (`home/<unit>/<command>`):
agents skip stops they have already visited, so every route needs a fresh one.

Ranges: a unit's `max_route_m` (the scenario's vehicle spec) bounds its route length, the way
home included when tours are closed (central.allocate leaves a target no route can take within
range unassigned, with the reason).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from central.allocate import RouteOptions
from messages.command import RouteStop

Point = tuple[float, float]
HOME_PREFIX = "home/"


def home_stop_id(vehicle_id: int, command_id: int) -> str:
    return f"{HOME_PREFIX}{vehicle_id}/{command_id}"


def is_home_stop(stop_id: str) -> bool:
    return stop_id.startswith(HOME_PREFIX)


@dataclass
class Homing:
    """return_to_base: whether routes come home. ranges_m: vehicle id -> max route (m).
    homes: vehicle id -> home (m, world frame), set from the first state seen. awaited:
    vehicle id -> the id of the home stop it was last sent (cleared once it is landed)."""

    return_to_base: bool
    ranges_m: Mapping[int, float] = field(default_factory=dict)
    homes: dict[int, Point] = field(default_factory=dict)
    awaited: dict[int, str] = field(default_factory=dict)

    def note_position(self, vehicle_id: int, xy: Point) -> None:
        """The first position of a vehicle is its home."""
        self.homes.setdefault(vehicle_id, xy)

    def home_stop(self, vehicle_id: int, command_id: int) -> RouteStop | None:
        """The home stop to append to a route sent now (None without return_to_base)."""
        if not self.return_to_base or vehicle_id not in self.homes:
            return None
        stop_id = home_stop_id(vehicle_id, command_id)
        self.awaited[vehicle_id] = stop_id
        x_m, y_m = self.homes[vehicle_id]
        return RouteStop(target_id=stop_id, x_m=x_m, y_m=y_m)

    def reached_home(self, vehicle_id: int, visited_ids: Sequence[str]) -> bool:
        """True once, when the vehicle has reached the home stop it was last sent."""
        stop_id = self.awaited.get(vehicle_id)
        if stop_id is None or stop_id not in visited_ids:
            return False
        del self.awaited[vehicle_id]
        return True

    def options(
        self,
        units: Sequence[int],
        target_xy: Sequence[Point],
        between: Callable[[Sequence[Point]], np.ndarray],
    ) -> tuple[RouteOptions, Callable[[Sequence[Point]], np.ndarray]]:
        """Route options for an allocation of these targets among these units, and the
        target-to-target lengths to use. For closed tours the lengths between targets and
        homes come from one call of `between` over targets and homes together, sliced for
        the allocator's calls (which ask for subsets of the targets)."""
        ranges = {u: float(self.ranges_m[u]) for u in units if u in self.ranges_m}
        if not self.return_to_base or not all(u in self.homes for u in units):
            return RouteOptions(max_route_m=ranges), between
        points = list(target_xy)
        full = np.asarray(between(points + [self.homes[u] for u in units]))
        count = len(points)
        back = {u: full[:count, count + row].tolist() for row, u in enumerate(units)}
        index = {xy: i for i, xy in reversed(list(enumerate(points)))}

        def among_targets(subset: Sequence[Point]) -> np.ndarray:
            rows = [index[xy] for xy in subset]
            return full[np.ix_(rows, rows)]

        return RouteOptions(return_costs=back, max_route_m=ranges), among_targets

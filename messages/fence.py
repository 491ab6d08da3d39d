"""The geofence (issue 13, item 4): a keep-in polygon and keep-out zones, world frame (m).

`[geofence]` in a scenario: `keep_in_m = [[x, y], ...]` (optional: the vehicles stay inside
it) and `[[geofence.keep_out]]` zones, each a `polygon_m` with, for quadrotors, the height band
`z_min_m`..`z_max_m` (m, world z) it covers (default: every height; a ground robot, z = 0, is
in the zones whose band reaches the ground, z_min_m <= 0). The agents enforce it onboard (a
keep-out zone is an obstacle of their planning map; a vehicle that finds itself outside the
keep-in holds and comes back, and reports `geofence_breach`), and the sim counts every true
position inside a keep-out zone. At run time the operator sets a new one (SetGeofence, `swarm
fence`) and central hands it to every agent with a version (Geofence).

Polygons are simple (no edge crosses another), of 3 or more vertices, in either winding.
The geometry here is pure Python (messages imports no numpy): the even-odd crossing rule for
point-in-polygon and the point-to-segment distance for clearances; agent/planning/fence.py
rasterises the same rule onto a grid with numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import msgspec

from messages.bounds import COUNTER_MAX, Metres, Point2
from messages.header import Header

Polygon = Sequence[tuple[float, float]]
GEOFENCE_BREACH = "geofence_breach"  # the agent's fault code while outside the keep-in
MAX_VERTICES = 256


class KeepOutZone(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A zone no vehicle's body centre may enter: polygon_m (world frame, m), and for
    quadrotors the heights z_min_m..z_max_m (m, world z) it covers (default: all)."""

    polygon_m: Annotated[tuple[Point2, ...], msgspec.Meta(max_length=MAX_VERTICES)]
    z_min_m: Metres = -1e6
    z_max_m: Metres = 1e6

    def __post_init__(self) -> None:
        if self.z_max_m <= self.z_min_m:
            raise ValueError("a keep-out zone needs z_max_m > z_min_m")

    def covers(self, x_m: float, y_m: float, z_m: float = 0.0) -> bool:
        """The point (m) is inside the zone's polygon and its height band (bounds included)."""
        return self.z_min_m <= z_m <= self.z_max_m and point_in_polygon(x_m, y_m, self.polygon_m)


class GeofenceSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[geofence]`: keep_in_m (empty: no keep-in) and the keep-out zones."""

    keep_in_m: Annotated[tuple[Point2, ...], msgspec.Meta(max_length=MAX_VERTICES)] = ()
    keep_out: Annotated[tuple[KeepOutZone, ...], msgspec.Meta(max_length=64)] = ()

    @property
    def active(self) -> bool:
        return bool(self.keep_in_m or self.keep_out)

    def outside_keep_in(self, x_m: float, y_m: float) -> bool:
        """The point (m) is outside the keep-in polygon (False when there is none)."""
        return bool(self.keep_in_m) and not point_in_polygon(x_m, y_m, self.keep_in_m)

    def keep_out_at(self, x_m: float, y_m: float, z_m: float = 0.0) -> int | None:
        """The index of the first keep-out zone covering the point (None: none does)."""
        for index, zone in enumerate(self.keep_out):
            if zone.covers(x_m, y_m, z_m):
                return index
        return None


class SetGeofence(msgspec.Struct, frozen=True, kw_only=True):
    """The operator sets the fleet's geofence at run time (`swarm fence`): it replaces the
    one in force (the scenario's, or the last set); an empty one clears it."""

    header: Header
    fence: GeofenceSpec


class Geofence(msgspec.Struct, frozen=True, kw_only=True):
    """Central's geofence in force, for every agent: version grows with each operator's
    change (central/fence_desk.py); an agent applies a higher one and reports its version in
    VehicleState (fence_version), which central's status lists per vehicle. Sent again until
    every live vehicle has acknowledged it."""

    header: Header
    version: Annotated[int, msgspec.Meta(ge=1, le=COUNTER_MAX)]
    fence: GeofenceSpec


def point_in_polygon(x_m: float, y_m: float, polygon: Polygon) -> bool:
    """Even-odd rule: a ray from the point toward +x crosses the polygon's edges an odd
    number of times. Points exactly on an edge may fall either way (the grid and the checks
    keep margins of a cell or more from edges)."""
    inside = False
    count = len(polygon)
    for k in range(count):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % count]
        if (y0 > y_m) != (y1 > y_m):
            x_cross = x0 + (y_m - y0) * (x1 - x0) / (y1 - y0)
            if x_m < x_cross:
                inside = not inside
    return inside


def distance_to_boundary_m(x_m: float, y_m: float, polygon: Polygon) -> float:
    """Euclidean distance (m) from the point to the polygon's nearest edge."""
    best = math.inf
    count = len(polygon)
    for k in range(count):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % count]
        dx, dy = x1 - x0, y1 - y0
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0.0 else ((x_m - x0) * dx + (y_m - y0) * dy) / length2
        t = min(1.0, max(0.0, t))
        best = min(best, math.hypot(x_m - (x0 + t * dx), y_m - (y0 + t * dy)))
    return best


def signed_area_m2(polygon: Polygon) -> float:
    """The shoelace area (m^2): positive counter-clockwise, negative clockwise."""
    count = len(polygon)
    return 0.5 * sum(
        polygon[k][0] * polygon[(k + 1) % count][1] - polygon[(k + 1) % count][0] * polygon[k][1]
        for k in range(count)
    )


def _segments_cross(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float], d: tuple[float, float]
) -> bool:
    """Closed segments ab and cd share a point (touching counts)."""

    def orient(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]) -> bool:
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(
            p[1], q[1]
        )

    d1, d2, d3, d4 = orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True
    return any(
        value == 0 and on(p, q, r)
        for value, p, q, r in ((d1, c, d, a), (d2, c, d, b), (d3, a, b, c), (d4, a, b, d))
    )


def polygon_problem(polygon: Polygon) -> str | None:
    """Why the polygon cannot be a fence (None: it can): fewer than 3 vertices, a
    non-finite vertex, two edges that cross or touch (not simple), or no area."""
    count = len(polygon)
    if count < 3:
        return f"a polygon needs at least 3 vertices, it has {count}"
    if not all(math.isfinite(v) for point in polygon for v in point):
        return "a vertex is not finite"
    edges = [(polygon[k], polygon[(k + 1) % count]) for k in range(count)]
    for i in range(count):
        for j in range(i + 1, count):
            if j == i + 1 or (i == 0 and j == count - 1):
                continue  # neighbours share their vertex
            if _segments_cross(*edges[i], *edges[j]):
                return f"edges {i} and {j} cross: the polygon is not simple"
    if abs(signed_area_m2(polygon)) < 1e-9:
        return "the polygon has no area"
    return None


# A fence's cells on a planning grid are those within half a cell's diagonal of the polygon
# (agent/planning/fence.py), inflated like obstacles; a point is a free cell of that map when
# it is at least the inflation plus a whole cell's diagonal (sqrt 2 cells) from the polygon's
# edge. Starts and targets must keep that clearance.
FENCE_MARGIN_CELLS = math.sqrt(2.0)


def fence_problems(
    fence: GeofenceSpec,
    width_m: float,
    height_m: float,
    points: Sequence[tuple[str, str, float, float]],
    clearance_m: float,
) -> list[tuple[str, str]]:
    """(field path, reason) of every problem of the fence on a width_m x height_m map: a
    polygon not simple or off the map; a point (path, what, x_m, y_m: starts and targets)
    outside the keep-in, inside a keep-out zone that reaches the ground, or closer than
    clearance_m (m) to either's edge."""
    problems: list[tuple[str, str]] = []
    polygons = [("geofence.keep_in_m", fence.keep_in_m)] if fence.keep_in_m else []
    polygons += [
        (f"geofence.keep_out[{k}].polygon_m", zone.polygon_m)
        for k, zone in enumerate(fence.keep_out)
    ]
    for path, polygon in polygons:
        found = polygon_problem(polygon)
        off = [p for p in polygon if not (0.0 <= p[0] <= width_m and 0.0 <= p[1] <= height_m)]
        if found is None and off:
            found = (
                f"vertex ({off[0][0]:g}, {off[0][1]:g}) is off the map "
                f"([0, {width_m:g}] x [0, {height_m:g}] m)"
            )
        if found is not None:
            problems.append((path, found))
    if problems:
        return problems
    for path, what, x_m, y_m in points:
        if fence.keep_in_m:
            gap_m = distance_to_boundary_m(x_m, y_m, fence.keep_in_m)
            if fence.outside_keep_in(x_m, y_m) or gap_m < clearance_m:
                where = "outside" if fence.outside_keep_in(x_m, y_m) else f"{gap_m:.2f} m inside"
                problems.append(
                    (
                        f"{path}.x_m",
                        f"{what} at ({x_m:g}, {y_m:g}) is {where} geofence.keep_in_m: it must "
                        f"be inside it by at least {clearance_m:.2f} m (inflation and a cell)",
                    )
                )
        for k, zone in enumerate(fence.keep_out):
            if zone.z_min_m > 0.0:
                continue  # above the ground: a start or a target under it is allowed
            gap_m = distance_to_boundary_m(x_m, y_m, zone.polygon_m)
            inside = point_in_polygon(x_m, y_m, zone.polygon_m)
            if inside or gap_m < clearance_m:
                where = "inside" if inside else f"{gap_m:.2f} m from"
                problems.append(
                    (
                        f"{path}.x_m",
                        f"{what} at ({x_m:g}, {y_m:g}) is {where} geofence.keep_out[{k}]: it "
                        f"must be at least {clearance_m:.2f} m from it (inflation and a cell)",
                    )
                )
    return problems

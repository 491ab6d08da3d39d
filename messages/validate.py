"""Is a scenario possible? Its geometry and its fleet, checked before anything starts.

The schema (messages/scenario.py) checks each field alone; this checks them together: every
vehicle starts, and every target lies, inside the map and clear of the inflated obstacles;
no two vehicles start overlapping; a rendezvous needs no more units than the fleet has; a
target's id is not also a vehicle's. Each problem is a ScenarioError naming the field and its
line, as the schema's errors do.

Inflation (m) = `[vehicle] body_radius_m` + `[agent] inflation_margin_m`: the clearance the
planner keeps from obstacles and from the map's edge (agent/planning/grid.py inflates the
known obstacles and the border by it), so a point closer than that is a cell the planner
cannot start from or reach. The check is the closed form on boxes, strict: a point at exactly
the inflation distance passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from messages.fence import FENCE_MARGIN_CELLS, fence_problems
from messages.scenario import Box, MapSpec, Scenario, ScenarioError, field_error
from messages.scenario_free import FreeAgentSpec


@dataclass(frozen=True)
class Problem:
    """One reason a scenario cannot run: the dotted field path and what is wrong with it."""

    path: str
    reason: str


def distance_to_box_m(x_m: float, y_m: float, box: Box) -> float:
    """Euclidean distance (m) from the point to the box's closest point; 0 inside it."""
    dx = max(box.xmin_m - x_m, 0.0, x_m - box.xmax_m)
    dy = max(box.ymin_m - y_m, 0.0, y_m - box.ymax_m)
    return math.hypot(dx, dy)


def point_problem(
    path: str, what: str, x_m: float, y_m: float, world: MapSpec, inflation_m: float
) -> Problem | None:
    """Why (x_m, y_m) cannot be a start or a goal: off the map, too close to its edge, or
    within inflation_m of an obstacle (known or not); None when it is clear."""
    for axis, value, size_m, name in (
        ("x_m", x_m, world.width_m, "width_m"),
        ("y_m", y_m, world.height_m, "height_m"),
    ):
        if not math.isfinite(value) or not inflation_m <= value <= size_m - inflation_m:
            where = "off the map" if not 0.0 <= value <= size_m else "too close to the map's edge"
            return Problem(
                f"{path}.{axis}",
                f"{what} at {axis} = {value:g} is {where}: it must lie in "
                f"[{inflation_m:.2f}, {size_m - inflation_m:.2f}] m (map.{name} = {size_m:g}, "
                f"less the inflation {inflation_m:.2f} m at each edge)",
            )
    for index, box in enumerate(world.obstacles):
        gap_m = distance_to_box_m(x_m, y_m, box)
        if gap_m < inflation_m:
            inside = "inside" if gap_m == 0.0 else f"{gap_m:.2f} m from"
            return Problem(
                f"{path}.x_m",
                f"{what} at ({x_m:g}, {y_m:g}) is {inside} map.obstacles[{index}] "
                f"({box.xmin_m:g}..{box.xmax_m:g} x {box.ymin_m:g}..{box.ymax_m:g} m): it must "
                f"be at least the inflation {inflation_m:.2f} m from every obstacle",
            )
    return None


def scenario_problems(
    scenario: Scenario, inflation_margin_m: float, fleet_size: int | None = None
) -> list[Problem]:
    """Every problem of the scenario, in file order. fleet_size: only the first N vehicles
    run (`swarm up --vehicles N`); None: all of them."""
    body_m = scenario.vehicle.body_radius_m
    inflation_m = body_m + inflation_margin_m
    count = len(scenario.vehicles) if fleet_size is None else fleet_size
    fleet = scenario.vehicles[:count]
    problems: list[Problem] = []
    for index, vehicle in enumerate(fleet):
        what = f"vehicle {vehicle.id}'s start"
        found = point_problem(
            f"vehicles[{index}]", what, vehicle.x_m, vehicle.y_m, scenario.map, inflation_m
        )
        problems += [found] if found else []
        for other in fleet[:index]:
            apart_m = math.hypot(vehicle.x_m - other.x_m, vehicle.y_m - other.y_m)
            if apart_m < 2.0 * body_m:
                problems.append(
                    Problem(
                        f"vehicles[{index}].x_m",
                        f"vehicle {vehicle.id} starts overlapping vehicle {other.id}: centres "
                        f"{apart_m:.2f} m apart, two bodies need {2.0 * body_m:.2f} m",
                    )
                )
    problems += _target_problems(scenario, inflation_m, [v.id for v in fleet])
    problems += _free_agent_problems(scenario)
    if scenario.geofence.active:  # messages/fence.py: the polygons, then the points
        clearance_m = inflation_m + FENCE_MARGIN_CELLS * scenario.map.cell_m
        points = [
            (f"vehicles[{i}]", f"vehicle {v.id}'s start", v.x_m, v.y_m) for i, v in enumerate(fleet)
        ]
        points += [
            (f"targets[{i}]", f"target {t.id}", t.x_m, t.y_m)
            for i, t in enumerate(scenario.targets)
        ]
        problems += [
            Problem(path, reason)
            for path, reason in fence_problems(
                scenario.geofence, scenario.map.width_m, scenario.map.height_m, points, clearance_m
            )
        ]
    problems += [
        Problem(f"faults[{index}].vehicle", f"names vehicle {fault.vehicle}, {_left_out(count)}")
        for index, fault in enumerate(scenario.faults)
        if fault.vehicle not in {v.id for v in fleet}
    ]
    return problems


def _target_problems(scenario: Scenario, inflation_m: float, fleet: list[int]) -> list[Problem]:
    problems: list[Problem] = []
    vehicle_names = {str(v.id) for v in scenario.vehicles}
    for index, target in enumerate(scenario.targets):
        path = f"targets[{index}]"
        if target.id in vehicle_names:
            problems.append(
                Problem(f"{path}.id", f"target id {target.id!r} is also a vehicle's id")
            )
        found = point_problem(
            path, f"target {target.id}", target.x_m, target.y_m, scenario.map, inflation_m
        )
        problems += [found] if found else []
        if target.units > len(fleet):
            problems.append(
                Problem(
                    f"{path}.units",
                    f"target {target.id} is a rendezvous of {target.units} units but "
                    f"{len(fleet)} vehicles run",
                )
            )
        missing = sorted(set(target.for_vehicles) - set(fleet))
        if missing:
            problems.append(
                Problem(
                    f"{path}.for_vehicles", f"names vehicles {missing}, {_left_out(len(fleet))}"
                )
            )
    return problems


def _free_agent_problems(scenario: Scenario) -> list[Problem]:
    """A free agent's id taken by a vehicle, a target or another free agent; a start off the
    map or within clearance_m / 2 of an obstacle or the map's edge (the distance the model
    never comes closer than, sim/targets/free_agent.py: it must hold from the start)."""
    problems: list[Problem] = []
    taken = {str(v.id): "a vehicle's" for v in scenario.vehicles}
    taken |= {t.id: "a target's" for t in scenario.targets}
    for index, agent in enumerate(scenario.free_agents):
        path = f"free_agents[{index}]"
        if agent.id in taken:
            problems.append(
                Problem(f"{path}.id", f"free agent id {agent.id!r} is also {taken[agent.id]} id")
            )
        taken.setdefault(agent.id, "another free agent's")
        found = point_problem(
            path,
            f"free agent {agent.id}",
            agent.x_m,
            agent.y_m,
            scenario.map,
            0.5 * agent.clearance_m,
        )
        problems += [found] if found else []
        problems += _route_problems(path, agent, scenario.map)
    return problems


def _route_problems(path: str, agent: FreeAgentSpec, world: MapSpec) -> list[Problem]:
    """A scripted route's first leg that comes within clearance_m / 2 of an obstacle or the
    map's edge, checked at points clearance_m / 4 apart (the first problem only)."""
    step_m = 0.25 * agent.clearance_m
    here = (agent.x_m, agent.y_m)
    for index, there in enumerate(agent.route):
        count = max(1, math.ceil(math.dist(here, there) / step_m))
        for k in range(1, count + 1):
            f = k / count
            x_m, y_m = here[0] + f * (there[0] - here[0]), here[1] + f * (there[1] - here[1])
            found = point_problem(
                f"{path}.route[{index}]",
                f"free agent {agent.id}'s leg to waypoint {index}",
                x_m,
                y_m,
                world,
                0.5 * agent.clearance_m,
            )
            if found:
                return [found]
        here = there
    return []


def _left_out(count: int) -> str:
    return f"which are not among the {count} vehicles that run"


def check_scenario(
    scenario: Scenario,
    text: str,
    source: str,
    inflation_margin_m: float,
    fleet_size: int | None = None,
) -> None:
    """Raise a ScenarioError for the scenario's first problem (its field and line named), and
    say how many more there are; return when it has none."""
    problems = scenario_problems(scenario, inflation_margin_m, fleet_size)
    if not problems:
        return
    first = problems[0]
    more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
    error: ScenarioError = field_error(text, source, first.path, first.reason + more)
    raise error

"""Bidding: the agent's answer to central's BidRequest, a path and its costs per target.

A free unit (idle, or arrived) bids as available; one on its way (or blocked) bids too,
unavailable, so that central may reallocate. Each bid's path is kept: when the GoTo for that
target follows while the vehicle has moved less than REUSE_BID_PATH_M, the path is reused
instead of planned again.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from agent.guidance.pure_pursuit import PursuitParams, min_travel_time_s
from agent.planning.astar import PlanStatus, WorldPath
from messages.central import BidRequest
from messages.command import GoTo
from messages.vehicle import BidCost, Mode

FREE_MODES = (Mode.IDLE, Mode.ARRIVED, Mode.PATROLLING)  # a patrolling unit has no task
BIDDING_MODES = (*FREE_MODES, Mode.GOING, Mode.BLOCKED)
REUSE_BID_PATH_M = 0.05  # a bid's path is reused by the GoTo if the vehicle moved less than this

Planner = Callable[[tuple[float, float], tuple[float, float]], WorldPath]
"""plan(start_xy, goal_xy) -> a path between them on the vehicle's map (metres, world frame)."""


def min_travel_s(path: WorldPath, yaw_rad: float, pursuit: PursuitParams) -> float:
    """The shortest time a vehicle heading yaw_rad covers `path` in with a timed carrot (s)."""
    turn = 0.0
    if len(path.points_xy) >= 2:
        dx, dy = path.points_xy[1] - path.points_xy[0]
        turn = math.remainder(math.atan2(dy, dx) - yaw_rad, math.tau)
    return min_travel_time_s(path.length_m, turn, pursuit)


class Bidder:
    """Costs for bid requests, and the paths planned for them."""

    def __init__(self, pursuit: PursuitParams) -> None:
        self.pursuit = pursuit
        self._paths: dict[str, tuple[tuple[float, float], WorldPath]] = {}

    def costs(
        self, request: BidRequest, mode: Mode, pose: tuple[float, float, float], plan: Planner
    ) -> tuple[bool, tuple[BidCost, ...]]:
        """(available, a cost per target); no costs from a unit that is holding or landed."""
        costs: list[BidCost] = []
        if mode in BIDDING_MODES:
            here = (pose[0], pose[1])
            for target in request.targets:
                path = plan(here, (target.x_m, target.y_m))
                self._paths[target.target_id] = (here, path)
                ok = path.status is PlanStatus.OK
                costs.append(
                    BidCost(
                        target_id=target.target_id,
                        reachable=ok,
                        path_length_m=path.length_m if ok else -1.0,
                        min_travel_s=min_travel_s(path, pose[2], self.pursuit) if ok else -1.0,
                    )
                )
        return mode in FREE_MODES, tuple(costs)

    def path_for(self, command: GoTo, here_xy: tuple[float, float]) -> WorldPath | None:
        """The bid's path to the GoTo's goal, if planned from (about) here; None otherwise."""
        cached = self._paths.pop(command.target_id, None)
        if cached is None:
            return None
        (bx, by), path = cached
        end = path.points_xy[-1] if len(path.points_xy) else None
        if (
            path.status is PlanStatus.OK
            and math.hypot(here_xy[0] - bx, here_xy[1] - by) < REUSE_BID_PATH_M
            and end is not None
            and math.hypot(end[0] - command.x_m, end[1] - command.y_m) < 1e-6
        ):
            return path
        return None

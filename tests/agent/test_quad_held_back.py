"""A quadrotor held back next to a parked neighbour (agent/quad_node.py with its 3D carrot,
agent/guidance/carrot3d.py): its setpoint must never pull it into that neighbour.

Found in `swarm up --mavlink` on city3d under load (tests/integration/test_mavlink_up.py, 1247
late ticks): vehicle 6 flew past vehicle 5, which hovered on its target at a crossing, lagged
its carrot while dodging, and the carrot's leash (look_ahead_m) stopped the carrot: its speed
went to 0, the avoider was given 0 as the preferred speed and switched itself off, and the
position setpoint, the carrot itself, pulled vehicle 6 into vehicle 5 at a few cm/s for 5 s of
sim time (two contacts, 0.48 m deep, in the sim's truth). The avoider is now given the speed
the carrot wants, not the speed the leash leaves it.

Here the lag is made certain: the sim is stopped (the vehicle does not move, as behind an
autopilot that does not keep up) while the agent computes its setpoints for 2 s of its clock.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np

from messages.command import GoTo
from messages.header import Header
from messages.scenario import load_scenario
from messages.vehicle import Mode
from sim.batch import BatchRun

CITY3D = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city3d.toml"
HOVER_AT = (10.0, 5.5)  # target T5, a street crossing, where vehicle 5 hovers
TICK_S = 0.01  # city3d's [sim] dt_s
HELD_FOR_TICKS = 200  # 2 s: more than look_ahead_m / max speed, so the leash stops the carrot


def goto(run: BatchRun, vehicle_id: int, x_m: float, y_m: float, command_id: int) -> None:
    header = Header(stamp_ns=0, sender="test", seq=command_id)
    run.inboxes[vehicle_id].append(
        GoTo(
            header=header,
            vehicle_id=vehicle_id,
            command_id=command_id,
            target_id=f"OP{command_id}",
            x_m=x_m,
            y_m=y_m,
        )
    )


def test_a_vehicle_held_back_is_not_pulled_into_a_parked_neighbour() -> None:
    scenario, _ = load_scenario(CITY3D)
    parked = scenario.vehicles[4]  # vehicle 5
    mover = msgspec.structs.replace(scenario.vehicles[5], x_m=13.2, y_m=5.5)  # on T3
    scenario = msgspec.structs.replace(scenario, vehicles=(parked, mover), targets=())
    run = BatchRun(scenario)
    five, six = run.agents[5], run.agents[6]
    goto(run, 5, *HOVER_AT, command_id=7)
    goto(run, 6, 13.2, 5.5, command_id=8)
    while run.sim.time_s < 30.0 and not (five.mode is six.mode is Mode.ARRIVED):
        run.step()
    assert five.mode is six.mode is Mode.ARRIVED
    goto(run, 6, 3.2, 5.5, command_id=9)  # west along the street, through the crossing
    guard_m = 2 * scenario.quadrotor.body_radius_m  # the bodies touch closer than this
    p5 = np.array(run.sim.quads[5].state.position_m)

    def distance_to_five() -> float:
        return float(np.linalg.norm(np.array(run.sim.quads[6].state.position_m) - p5))

    while run.sim.time_s < 60.0 and not (six.mode is Mode.GOING and distance_to_five() < 1.1):
        run.step()
    assert six.mode is Mode.GOING and distance_to_five() < 1.1
    here = np.array(run.sim.quads[6].state.position_m)
    estimate = six.estimate
    assert estimate is not None
    last_intent = six.neighbours.within(*p5[:2], 1.0, six._now_s())[0]
    assert last_intent.vehicle_id == 5 and last_intent.parked
    leashed = 0
    for _ in range(HELD_FOR_TICKS):  # the agent's clock goes on, the vehicle does not move
        stamp_ns = (six.estimation.last_stamp_ns or 0) + int(TICK_S * 1e9)
        six.estimation.last_stamp_ns = stamp_ns
        # vehicle 5 goes on hovering and saying so (its Intent, as it last sent it, anew)
        header = msgspec.structs.replace(last_intent.header, stamp_ns=stamp_ns)
        six.neighbours.receive(msgspec.structs.replace(last_intent, header=header), stamp_ns / 1e9)
        setpoint = six._setpoint(estimate, TICK_S)
        assert setpoint is not None
        carrot = six.last_carrot
        assert carrot is not None
        leashed += math.hypot(*carrot.velocity_mps) == 0.0 and not carrot.arrived
        wanted = np.array(setpoint.position_m)
        # never a setpoint inside vehicle 5, nor one that draws 6 closer once it is that close
        assert np.linalg.norm(wanted - p5) >= min(guard_m, np.linalg.norm(here - p5)), (
            wanted,
            here,
            p5,
        )
    assert leashed > 0  # the case of the bug: the leash stopped the carrot

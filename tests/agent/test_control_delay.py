"""The wheel loops of an agent whose actuations arrive late (agent/pipeline/control.py): the
control stage on the simulated differential drive (sim/vehicles/diffdrive.py, the oracle),
the vehicle running on the duties of DELAY ticks ago, as the real-time sim applies them when
the agent is overloaded.

The loops tuned for a fresh duty every tick are unstable from 3 ticks of delay: a limit cycle
even at a zero setpoint, which walks a standing robot about (the 64-agent real-time city: 79
wall contacts). An overloaded agent drives with the detuned loops; they must settle from 3 up
to 12 ticks late (0.6 s at 20 Hz: what the city's agents, answering about every third
reading, showed). Settled: the wheel-speed error of the last SETTLED_S under 1 % of the
speed (a stable loop's error decays to none; an unstable one keeps a cycle of several rad/s).
"""

from __future__ import annotations

import pytest

from agent.control.pi import PIGains
from agent.guidance.pure_pursuit import GuidanceOutput
from agent.pipeline.control import Control, ControlInput
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step

DRIVE = DiffDriveParams()
DT_S = 0.05  # the sim's tick
RUN_TICKS = 600  # 30 s
SETTLED_S = 5.0
SPEED_RADPS = 10.0  # a steady drive, below the 15 rad/s of duty 1


def run(delay_ticks: int, overloaded: bool, speed_radps: float) -> tuple[float, float]:
    """(worst wheel-speed error over the last SETTLED_S, rad/s; distance moved in it, m), from
    rest for a drive, from wheels spinning 6 and 3 rad/s for a standstill (setpoint 0)."""
    control = Control(PIGains(), DRIVE.max_wheel_speed_radps, DRIVE.axle_length_m)
    spin = (6.0, 3.0) if speed_radps == 0.0 else (0.0, 0.0)
    truth = DiffDriveState(0.0, 0.0, 0.0, wheel_left_radps=spin[0], wheel_right_radps=spin[1])
    command = None
    if speed_radps:
        v = speed_radps * DRIVE.wheel_radius_m
        command = GuidanceOutput(v, 0.0, (0.0, 0.0), 0.0, 10.0, False)
    radii = (DRIVE.wheel_radius_m, DRIVE.wheel_radius_m)
    measured, duties = spin, []
    worst, settled_from = 0.0, None
    for k in range(RUN_TICKS):
        out = control.step(ControlInput(command, False, radii, measured, DT_S, overloaded))
        duties.append((out.duty_left, out.duty_right))
        left, right = duties[max(0, k - delay_ticks)]
        before = truth
        truth = step(truth, DRIVE, left, right, DT_S)
        measured = (
            0.5 * (before.wheel_left_radps + truth.wheel_left_radps),
            0.5 * (before.wheel_right_radps + truth.wheel_right_radps),
        )
        if (RUN_TICKS - k) * DT_S <= SETTLED_S:
            if settled_from is None:
                settled_from = (truth.x_m, truth.y_m)
            worst = max(worst, *(abs(m - speed_radps) for m in measured))
    assert settled_from is not None
    if speed_radps:
        return worst, 0.0
    moved = ((truth.x_m - settled_from[0]) ** 2 + (truth.y_m - settled_from[1]) ** 2) ** 0.5
    return worst, moved


@pytest.mark.parametrize("speed_radps", [SPEED_RADPS, 0.0])
def test_the_tuned_loops_cycle_three_ticks_late(speed_radps: float) -> None:
    """What the detuning is for: the stock loops three ticks late do not settle."""
    worst, _ = run(3, overloaded=False, speed_radps=speed_radps)
    assert worst > 1.0


@pytest.mark.parametrize("delay_ticks", [0, 3, 6, 12])
def test_an_overloaded_agents_loops_settle_while_late(delay_ticks: int) -> None:
    worst, _ = run(delay_ticks, overloaded=True, speed_radps=SPEED_RADPS)
    assert worst < 0.01 * SPEED_RADPS


@pytest.mark.parametrize("delay_ticks", [3, 6, 12])
def test_an_overloaded_robot_told_to_stand_still_stands_still(delay_ticks: int) -> None:
    """Not a millimetre in the last SETTLED_S (the stock loops walk it about)."""
    worst, moved = run(delay_ticks, overloaded=True, speed_radps=0.0)
    assert worst < 0.01 * SPEED_RADPS and moved < 1e-3

"""The simulator's fault injection: each kind changes the world the way it says."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from messages.header import Header
from messages.keys import Keys
from messages.scenario import FaultSpec, Scenario
from messages.sim import Actuation, CameraFrame, FaultRefusal, InjectFault, Sensors
from sim.config import sim_config
from sim.node import SimNode

KEYS = Keys("f")
H = Header(stamp_ns=0, sender="test/0", seq=0)


def node(*faults: dict) -> SimNode:
    scenario = msgspec.convert(
        {
            "name": "f",
            "map": {"width_m": 20.0, "height_m": 20.0},
            "vehicles": [{"id": 1, "x_m": 5.0, "y_m": 10.0}, {"id": 2, "x_m": 5.0, "y_m": 5.0}],
            "faults": list(faults),
            "sim": {"camera_dropout": 0.0, "camera_std_m": 0.0, "encoder_std_radps": 0.0},
        },
        Scenario,
    )
    return SimNode(scenario, sim_config(scenario), KEYS, np.random.default_rng(0))


def drive(sim: SimNode, seconds: float, duty: tuple[float, float] = (0.5, 0.5)) -> list:
    outputs = []
    while sim.time_s < seconds:
        outputs.append(sim.outputs())
        sim.advance(
            {
                v: Actuation(
                    header=H, tick=sim.tick, vehicle_id=v, duty_left=duty[0], duty_right=duty[1]
                )
                for v in (1, 2)
            }
        )
    return outputs


def pose(sim: SimNode, vid: int = 1) -> tuple[float, float, float]:
    state = sim.vehicles[vid].state
    return state.x_m, state.y_m, state.yaw_rad


def test_a_larger_left_wheel_curves_right() -> None:
    sim = node({"kind": "wheel_radius", "vehicle": 1, "scale": 1.5, "wheel": "left"})
    drive(sim, 2.0)
    assert pose(sim, 1)[2] < -0.3 and abs(pose(sim, 2)[2]) < 1e-9


def test_a_blocked_wheel_does_not_turn_and_the_robot_spins() -> None:
    sim = node({"kind": "wheel_blocked", "vehicle": 1, "wheel": "right", "at_s": 1.0})
    drive(sim, 3.0)
    assert sim.vehicles[1].state.wheel_right_radps == 0.0
    assert sim.vehicles[1].state.wheel_left_radps > 5.0
    assert pose(sim, 1)[2] < -1.0  # turned right about the blocked wheel


def test_a_dead_motor_lets_its_wheel_stop() -> None:
    sim = node({"kind": "motor_dead", "vehicle": 1, "wheel": "left", "at_s": 0.5})
    drive(sim, 2.0)
    assert abs(sim.vehicles[1].state.wheel_left_radps) < 0.01


def test_a_kidnap_moves_the_robot_once() -> None:
    sim = node({"kind": "kidnap", "vehicle": 1, "at_s": 1.0, "dx_m": 0.0, "dy_m": 0.5})
    drive(sim, 0.95, (0.0, 0.0))
    before = pose(sim, 1)
    drive(sim, 3.0, (0.0, 0.0))
    after = pose(sim, 1)
    assert after[1] - before[1] == pytest.approx(0.5) and after[0] == pytest.approx(before[0])


def _fixes(outputs: list, vid: int) -> list:
    return [
        f
        for out in outputs
        for _, m in out
        if isinstance(m, CameraFrame)
        for f in m.fixes
        if f.object_id == str(vid)
    ]


def test_camera_dropout_and_bias() -> None:
    sim = node(
        {"kind": "camera_dropout", "vehicle": 1, "at_s": 1.0, "duration_s": 1.0},
        {"kind": "camera_bias", "vehicle": 2, "dx_m": 0.1},
    )
    outputs = drive(sim, 3.0, (0.0, 0.0))
    assert len(_fixes(outputs, 1)) == pytest.approx(20, abs=1)  # 30 frames, 10 missed
    assert all(f.x_m == pytest.approx(5.1) for f in _fixes(outputs, 2))


def _sensors(outputs: list, vid: int) -> list[Sensors]:
    return [m for out in outputs for _, m in out if isinstance(m, Sensors) and m.vehicle_id == vid]


def test_encoder_noise_and_loss() -> None:
    sim = node(
        {"kind": "encoder_noise", "vehicle": 1, "std_radps": 1.0},
        {"kind": "encoder_loss", "vehicle": 2, "at_s": 1.0},
    )
    outputs = drive(sim, 4.0)
    noisy = np.array([s.wheel_left_radps for s in _sensors(outputs, 1)][20:])
    assert 0.8 < np.std(noisy) < 1.2
    lost = _sensors(outputs, 2)
    assert all(s.encoders_valid for s in lost[:20]) and not any(s.encoders_valid for s in lost[21:])


def test_battery_drains() -> None:
    sim = node({"kind": "battery_drain", "vehicle": 1, "rate_per_s": 0.1})
    outputs = drive(sim, 5.0)
    assert _sensors(outputs, 1)[-1].battery_fraction == pytest.approx(0.5, abs=0.02)
    assert _sensors(outputs, 2)[-1].battery_fraction == 1.0


def test_a_dropped_link_gets_no_sensors_and_the_watchdog_stops_the_motors() -> None:
    sim = node({"kind": "link_drop", "vehicle": 1, "at_s": 1.0})
    outputs = drive(sim, 3.0)
    assert len(_sensors(outputs, 1)) == 20
    state = sim.vehicles[1].state
    assert math.hypot(state.wheel_left_radps, state.wheel_right_radps) < 0.1
    assert math.hypot(sim.vehicles[2].state.wheel_left_radps, 0.0) > 5.0  # the other drives on


def test_faults_injected_at_run_time_count_from_now() -> None:
    sim = node()
    drive(sim, 2.0)
    spec = FaultSpec(kind="camera_bias", vehicle=1, at_s=0.5, duration_s=1.0, dx_m=0.2)
    added = sim.inject(InjectFault(header=H, fault=spec))
    assert added.at_s == pytest.approx(2.5)
    listing = sim.fault_list()
    assert listing.faults == (added,) and listing.active == (False,)
    drive(sim, 2.6)
    assert sim.fault_list().active == (True,)


def test_a_fault_on_an_unknown_vehicle_is_a_scenario_error() -> None:
    with pytest.raises(msgspec.ValidationError, match="do not have|does not have"):
        node({"kind": "kidnap", "vehicle": 9})


def test_camera_frames_arrive_late_but_stamped_when_taken() -> None:
    scenario = msgspec.convert(
        {
            "name": "late",
            "map": {"width_m": 5.0, "height_m": 5.0},
            "vehicles": [{"id": 1, "x_m": 1.0, "y_m": 1.0}],
            "sim": {"camera_latency_s": 0.3, "camera_dropout": 0.0},
        },
        Scenario,
    )
    sim = SimNode(scenario, sim_config(scenario), KEYS, np.random.default_rng(0))
    delivered = []
    while sim.time_s < 2.0:
        delivered += [
            (sim.time_ns, m.capture_ns) for _, m in sim.outputs() if isinstance(m, CameraFrame)
        ]
        sim.advance({})
    assert len(delivered) == 17  # frames of 0.0 .. 1.6 s; later ones are still on their way
    assert all(sent - taken == 300_000_000 for sent, taken in delivered)


def _inject(sim: SimNode, seq: int, **fault: object) -> object:
    header = Header(stamp_ns=0, sender="operator/fault/1", seq=seq)
    return sim.inject(InjectFault(header=header, fault=FaultSpec(**fault)))  # type: ignore[arg-type]


def test_a_fault_for_an_unknown_vehicle_is_refused_with_the_reason() -> None:
    sim = node()  # vehicles 1 and 2
    refusal = _inject(sim, 5, kind="wheel_blocked", vehicle=9)
    assert isinstance(refusal, FaultRefusal)
    assert "vehicle 9 does not exist (the vehicles are 1, 2)" in refusal.reason
    listing = sim.fault_list()
    assert listing.faults == () and listing.refused == (refusal,)
    assert (refusal.sender, refusal.seq) == ("operator/fault/1", 5)


@pytest.mark.parametrize(
    ("dx_m", "dy_m", "accepted"),
    [
        (50.0, 0.0, False),  # vehicle 1 at x = 5 on a 20 m map: x = 55 is off it
        (-4.95, 0.0, False),  # x = 0.05 < body_radius_m 0.09: the body leaves the map
        (-4.9, 0.0, True),  # x = 0.1 >= 0.09: inside
        (3.0, 4.0, True),
    ],
)
def test_a_kidnap_off_the_map_is_refused(dx_m: float, dy_m: float, accepted: bool) -> None:
    sim = node()
    result = _inject(sim, 1, kind="kidnap", vehicle=1, dx_m=dx_m, dy_m=dy_m)
    assert isinstance(result, FaultSpec) is accepted
    drive(sim, 0.2, (0.0, 0.0))
    x_m = sim.vehicles[1].state.x_m
    assert x_m == pytest.approx(5.0 + dx_m if accepted else 5.0, abs=1e-6)
    if not accepted:
        assert isinstance(result, FaultRefusal) and "off the 20 x 20 m map" in result.reason


def test_a_repeated_injection_is_applied_once() -> None:
    sim = node()
    assert isinstance(_inject(sim, 3, kind="camera_dropout", vehicle=2), FaultSpec)
    assert _inject(sim, 3, kind="camera_dropout", vehicle=2) is None
    assert len(sim.fault_list().faults) == 1


def test_a_scenario_kidnap_that_would_leave_the_map_is_refused_when_due() -> None:
    sim = node({"kind": "kidnap", "vehicle": 1, "at_s": 0.5, "dx_m": -10.0})  # x = 5 - 10 < 0
    drive(sim, 1.0, (0.0, 0.0))
    assert sim.vehicles[1].state.x_m == pytest.approx(5.0, abs=1e-6)
    (refusal,) = sim.fault_list().refused
    assert refusal.sender == "sim" and refusal.fault.kind == "kidnap"
    assert sim.new_refusals == [refusal]  # for the process to log


@pytest.mark.parametrize(
    ("dy_m", "accepted"),
    [
        (-4.85, False),  # vehicle 1 to (5, 5.15): 0.15 m from vehicle 2's centre < 2 x 0.09 m
        (-4.8, True),  # (5, 5.2): 0.2 m apart, the bodies clear
    ],
)
def test_a_kidnap_onto_another_robot_is_refused(dy_m: float, accepted: bool) -> None:
    """The chaos campaign's seed 3 kidnapped a robot onto another: the contact was the
    fault's. A robot picked up is put down where it fits, or the kidnap is refused."""
    sim = node()
    result = _inject(sim, 1, kind="kidnap", vehicle=1, dx_m=0.0, dy_m=dy_m)
    assert isinstance(result, FaultSpec) is accepted
    if not accepted:
        assert isinstance(result, FaultRefusal) and "onto vehicle 2" in result.reason

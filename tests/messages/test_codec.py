"""The codec: every message round-trips; bad input is dropped and counted, never raised."""

from __future__ import annotations

import msgspec
import pytest

from messages.central import Assignment, BidRequest, CentralStatus, TargetInfo
from messages.codec import Decoder, Rejections, encode
from messages.command import Command, GoTo, Hold, Land
from messages.header import SCHEMA_VERSION, Header, Stamper
from messages.sim import Actuation, CameraFrame, Clock, Fix, Sensors, TruePose, TrueTarget, Truth
from messages.vehicle import Bid, BidCost, Health, HealthLevel, Mode, VehicleState

H = Header(stamp_ns=123, sender="test/0", seq=4)

SAMPLES = [
    Clock(header=H, tick=3, sim_time_ns=150, dt_ns=50, lockstep=True),
    Sensors(
        header=H,
        tick=1,
        vehicle_id=2,
        wheel_left_radps=1.5,
        wheel_right_radps=-0.5,
        range_hits_xy=((1.0, 2.0),),
        range_radius_m=1.0,
    ),
    Actuation(header=H, tick=1, vehicle_id=2, duty_left=0.25, duty_right=-1.0),
    CameraFrame(
        header=H,
        capture_ns=100,
        position_std_m=0.01,
        fixes=(
            Fix(object_kind="vehicle", object_id="1", x_m=0.5, y_m=0.25),
            Fix(object_kind="target", object_id="T1", x_m=3.0, y_m=1.0),
        ),
    ),
    Truth(
        header=H,
        tick=2,
        sim_time_ns=100,
        vehicles=(TruePose(vehicle_id=1, x_m=1.0, y_m=2.0, yaw_rad=0.5),),
        targets=(TrueTarget(target_id="T1", x_m=1.0, y_m=1.0, appeared=False),),
    ),
    VehicleState(
        header=H,
        vehicle_id=1,
        x_m=1.0,
        y_m=2.0,
        yaw_rad=0.1,
        speed_mps=0.2,
        turn_rate_radps=0.0,
        position_std_m=0.01,
        carrot_x_m=1.2,
        carrot_y_m=2.0,
        mode=Mode.GOING,
        task_id="T1",
        path_remaining_m=3.0,
    ),
    Health(header=H, vehicle_id=1, level=HealthLevel.DEGRADED, fault_codes=("wheel",)),
    Bid(
        header=H,
        vehicle_id=1,
        round_id=7,
        available=True,
        costs=(BidCost(target_id="T1", reachable=True, path_length_m=3.5),),
    ),
    BidRequest(header=H, round_id=7, targets=(TargetInfo(target_id="T1", x_m=1.0, y_m=2.0),)),
    Assignment(
        header=H,
        round_id=7,
        target_id="T1",
        vehicle_id=1,
        free_vehicles=(1, 2),
        bids={1: BidCost(target_id="T1", reachable=True, path_length_m=3.5)},
    ),
    CentralStatus(header=H, vehicles=(), targets=()),
]


@pytest.mark.parametrize("message", SAMPLES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(message: object) -> None:
    rejections = Rejections()
    decoded = Decoder(type(message), rejections).decode("k", encode(message))
    assert decoded == message
    assert rejections.snapshot() == ({"k": 1}, {})


@pytest.mark.parametrize(
    "command",
    [
        GoTo(header=H, vehicle_id=1, command_id=1, target_id="T1", x_m=1.0, y_m=2.0),
        Hold(header=H, vehicle_id=1, command_id=2),
        Land(header=H, vehicle_id=1, command_id=3),
    ],
)
def test_command_union_decodes_by_tag(command: object) -> None:
    decoded = Decoder(Command, Rejections()).decode("cmd", encode(command))
    assert decoded == command and type(decoded) is type(command)


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xff\xfe garbage",
        b"\x93\x01\x02\x03",
        encode({"header": 1}),
        encode(Hold(header=H, vehicle_id=1, command_id=2)),  # the wrong type for a Sensors key
    ],
)
def test_bad_input_is_dropped_and_counted(payload: bytes) -> None:
    rejections = Rejections()
    decoder = Decoder(Sensors, rejections)
    assert decoder.decode("zs/f/sim/1/sensors", payload) is None
    assert decoder.decode("zs/f/sim/1/sensors", payload) is None
    received, rejected = rejections.snapshot()
    assert received == {} and rejected == {"zs/f/sim/1/sensors": 2}


def test_other_schema_version_is_rejected() -> None:
    old = Header(stamp_ns=0, sender="agent/9", seq=0, schema_version=SCHEMA_VERSION + 1)
    rejections = Rejections()
    message = Actuation(header=old, tick=0, vehicle_id=9, duty_left=0.0, duty_right=0.0)
    assert Decoder(Actuation, rejections).decode("a", encode(message)) is None
    assert rejections.snapshot()[1] == {"a": 1}


def test_messages_are_frozen() -> None:
    with pytest.raises(AttributeError):
        SAMPLES[0].tick = 5  # type: ignore[attr-defined]


def test_stamper_counts_per_key() -> None:
    stamper = Stamper("sim/0")
    seqs = [stamper.header("a", 0).seq, stamper.header("a", 0).seq, stamper.header("b", 0).seq]
    assert seqs == [0, 1, 0]
    assert msgspec.structs.asdict(stamper.header("a", 5))["sender"] == "sim/0"

"""Messages between the simulator (the world) and the vehicles' agents.

Frames: the world frame is ENU-like and planar for ground robots: x east (m), y north (m), yaw
counter-clockwise from +x (rad).
"""

from __future__ import annotations

from typing import Literal

import msgspec

from messages.bounds import (
    FiniteFloat,
    Fraction,
    Metres,
    Name,
    NonNegativeFinite,
    Point2,
    Point3,
    StampNs,
    Tick,
    Vector3,
    VehicleId,
)
from messages.header import Header
from messages.scenario import FaultSpec
from messages.sightings import SightingList, TrueFreeAgent


class Clock(msgspec.Struct, frozen=True, kw_only=True):
    """The simulation clock, published by the sim at every tick.

    tick: index of the tick; sim_time_ns = tick * dt_ns.
    lockstep: True when tick k+1 waits for every live agent's Actuation of tick k.
    """

    header: Header
    tick: Tick
    sim_time_ns: StampNs
    dt_ns: StampNs
    lockstep: bool


class TickBarrier(msgspec.Struct, frozen=True, kw_only=True):
    """Sim -> central, in lockstep: every live agent has answered tick `tick` (sim_time_ns).

    reports: vehicle id -> the header.seq of the newest VehicleState, Bid and Health it
    published before its answer (Actuation.report_seqs); camera_seq: the newest CameraFrame's.
    Zenoh keeps each sender's order on the wire, but zenoh-python hands each subscriber's
    samples to the process on a thread of its own, so a barrier can overtake a state: central
    waits until it holds these before it handles the tick. The sim starts tick + 1 only once
    central has answered (TickAnswer) or its timeout passes: central decides on the sim clock,
    and the sim never runs ahead of its decisions.
    """

    header: Header
    tick: Tick
    sim_time_ns: StampNs
    reports: dict[VehicleId, tuple[Tick, Tick, Tick]] = {}
    camera_seq: Tick = -1


class TickAnswer(msgspec.Struct, frozen=True, kw_only=True):
    """Central -> sim, in lockstep: central has handled tick `tick` and published what it
    decided. command_seqs: vehicle id -> header.seq of the newest command central sent it;
    bid_request_seq: the newest BidRequest's (-1: none). The sim puts them in each vehicle's
    next Sensors (central_seqs), and the agent waits for them before it steps that tick."""

    header: Header
    tick: Tick
    command_seqs: dict[VehicleId, Tick] = {}
    bid_request_seq: Tick = -1


class ImuSample(msgspec.Struct, frozen=True, kw_only=True, array_like=True):
    """One IMU sample of a quadrotor, body frame (front/left/up), taken at stamp_ns (sim time):
    gyro_radps angular rate, accel_mps2 specific force (level at rest: (0, 0, +g))."""

    stamp_ns: StampNs
    gyro_radps: Vector3
    accel_mps2: Vector3


class Sensors(msgspec.Struct, frozen=True, kw_only=True):
    """What one vehicle's own sensors measured over the tick that ended at header.stamp_ns.

    wheel_*_radps: wheel encoder speeds (rad/s), averaged over the last tick, with noise.
    range_hits_xy: world points (m) of obstacles seen by the range sensor this tick (unknown ones
        included; known ones too: the agent adds what it lacks).
    range_radius_m: the range sensor's reach; 0 when the vehicle has none.
    encoders_valid: False when the encoders gave no reading this tick (wheel fields are 0).
    battery_fraction: the battery's state of charge, 0..1.
    neighbour_*: a neighbour_link fault in force: the vehicle's radio delivers what the
        neighbours send this late (s) and loses this fraction of it.
    Quadrotors only (ground robots leave them at their defaults; wheel fields are then 0):
    imu: the IMU samples taken during the tick, oldest first (>= 200 Hz).
    barometer_altitude_m: the barometer's altitude (m, world z, with drift), None when none.
    battery_voltage_v: terminal voltage of the pack (V), 0 when not modelled.
    range_hits_xyz: world points (m) on obstacle surfaces within range_radius_m of the 3D range
        sensor (sim/world.py range_hits_3d), known ones included as in range_hits_xy; () on
        the ticks between two of its readings (it reads at 10 Hz) or when there is none.
    central_seqs: in lockstep, (header.seq of central's newest command to this vehicle, of its
        newest BidRequest) when it answered the previous tick (TickAnswer); the agent waits
        for them before stepping, so a step's inbox does not depend on thread timing.
    camera_seq: header.seq of the newest CameraFrame the sim published before these Sensors
        (-1: none); the agent waits for it likewise.
    intent_seqs: in lockstep, vehicle id -> header.seq of the newest Intent that vehicle had
        published when it answered the previous tick (Actuation.intent_seq); the agent waits
        for its neighbours' before stepping, so what it avoids does not depend on thread timing.
    """

    header: Header
    tick: Tick
    vehicle_id: VehicleId
    wheel_left_radps: FiniteFloat
    wheel_right_radps: FiniteFloat
    range_hits_xy: tuple[Point2, ...] = ()
    range_radius_m: NonNegativeFinite = 0.0
    encoders_valid: bool = True
    battery_fraction: FiniteFloat = 1.0
    neighbour_delay_s: NonNegativeFinite = 0.0
    neighbour_drop_fraction: Fraction = 0.0
    imu: tuple[ImuSample, ...] = ()
    barometer_altitude_m: FiniteFloat | None = None
    battery_voltage_v: FiniteFloat = 0.0
    range_hits_xyz: tuple[Point3, ...] = ()
    central_seqs: tuple[Tick, Tick] = (-1, -1)
    camera_seq: Tick = -1
    intent_seqs: dict[VehicleId, Tick] = msgspec.field(default_factory=dict)
    # the tick of the actuation the vehicle ran on over the tick that ended here (None: not
    # known, e.g. an autopilot; -1: none, its watchdog had stopped the motors): an agent
    # whose own newest answer is not the one in force knows the reading is not its doing
    applied_tick: Tick | None = None
    # the sim's pace (Clock.lockstep), so that the agent publishes its streams (actuation,
    # state, intent) with the QoS of the run's mode (messages/topics.py Qos.stream)
    lockstep: bool = True
    # the free agents its detection sensor saw at this reading (messages/sightings.py); it
    # reads at the camera's rate, so () on the ticks between and when it saw nothing
    sightings: SightingList = ()


class Actuation(msgspec.Struct, frozen=True, kw_only=True):
    """Motor commands for one vehicle, answering tick `tick` (this is also the lockstep ack).

    duty_*: motor duty cycle in [-1, 1]; the wheel's speed tends to duty * max wheel speed.
    rotor_speeds_radps: a quadrotor's commanded rotor speeds W1..W4 (front, right, rear, left;
        rad/s), held over the tick; () for a ground robot (duties 0 for a quadrotor).
    report_seqs: header.seq of the newest VehicleState, Bid and Health this agent published
        before this actuation (-1: none yet). In lockstep the sim hands them to central in its
        TickBarrier, so that central waits for them before it handles the tick.
    intent_seq: header.seq of the newest Intent it published before this actuation (-1:
        none); in lockstep the sim names it to the neighbours (Sensors.intent_seqs).
    """

    header: Header
    tick: Tick
    vehicle_id: VehicleId
    duty_left: FiniteFloat
    duty_right: FiniteFloat
    rotor_speeds_radps: tuple[FiniteFloat, ...] = ()
    report_seqs: tuple[Tick, Tick, Tick] = (-1, -1, -1)
    intent_seq: Tick = -1


class Fix(msgspec.Struct, frozen=True, kw_only=True):
    """One object seen by the overhead camera: a position in the world frame (m).

    z_m: its height (m, world z; 0 for what is on the ground). yaw_rad: a quadrotor's yaw as
    seen by the camera (rad, [-pi, pi)), None for others. object_kind "free_agent": a moving
    target (scenario [[free_agents]]), shown from its first sighting by a vehicle on.
    """

    object_kind: Literal["vehicle", "target", "free_agent"]
    object_id: Name
    x_m: Metres
    y_m: Metres
    z_m: Metres = 0.0
    yaw_rad: FiniteFloat | None = None


class CameraFrame(msgspec.Struct, frozen=True, kw_only=True):
    """One overhead camera frame: every visible vehicle and target, with noise and dropouts.

    capture_ns: when the image was taken (sim time); header.stamp_ns is when it was sent.
    """

    header: Header
    capture_ns: StampNs
    fixes: tuple[Fix, ...]
    position_std_m: NonNegativeFinite


class TruePose(msgspec.Struct, frozen=True, kw_only=True):
    """A vehicle's true pose (ground truth; agents never read it).

    z_m: height of the body's reference point (m, world z; 0 on the ground). roll_rad,
    pitch_rad: a quadrotor's attitude (Z-Y-X, rad). crashed: it touched down too fast.
    """

    vehicle_id: VehicleId
    x_m: Metres
    y_m: Metres
    yaw_rad: FiniteFloat
    z_m: Metres = 0.0
    roll_rad: FiniteFloat = 0.0
    pitch_rad: FiniteFloat = 0.0
    crashed: bool = False


class TrueTarget(msgspec.Struct, frozen=True, kw_only=True):
    """A target's true position and whether it has appeared yet."""

    target_id: Name
    x_m: Metres
    y_m: Metres
    appeared: bool


class VehicleContact(msgspec.Struct, frozen=True, kw_only=True):
    """Two vehicles' bodies overlapping (true poses): one episode, from start_s while ongoing.

    depth_m: the largest overlap seen, r_a + r_b - centre distance (horizontal), metres.
    """

    vehicle_a: int
    vehicle_b: int
    start_s: float
    depth_m: float
    ongoing: bool


class Crash(msgspec.Struct, frozen=True, kw_only=True):
    """A quadrotor touching down faster than its model's touchdown_speed_mps at at_s (sim s)."""

    vehicle_id: int
    at_s: float
    touchdown_speed_mps: float


class AgentTiming(msgspec.Struct, frozen=True, kw_only=True):
    """How one agent answered its ticks, measured by the sim on its own wall clock.

    answered: actuations received since the start. late: those that arrived after their
    tick's deadline (the sim had moved on to a later tick). missed: ticks the sim moved on
    from before that tick's actuation arrived (the late ones and the never answered ones,
    e.g. readings an agent skipped). latency_p50_ms / latency_p99_ms: from the sim
    publishing a tick's sensors to receiving that tick's actuation (wall ms), over the run.
    """

    vehicle_id: int
    answered: int
    late: int
    missed: int
    latency_p50_ms: float
    latency_p99_ms: float


class Truth(msgspec.Struct, frozen=True, kw_only=True):
    """Ground truth of the world at one tick: for tests, the live view, summaries and recordings.

    late_ticks: lockstep ticks that started after the timeout instead of on every agent's answer.
    collisions: times a vehicle's body started overlapping an obstacle or the map's edge.
    vehicle_contacts: every contact between two vehicles since the start (the first
        MAX_CONTACTS_LISTED of them); vehicle_contact_count counts them all.
    crashes: every crash (a too fast touchdown) since the start; any fails the run.
    timing: how each agent met its ticks' deadlines (AgentTiming), about once a second.
    """

    header: Header
    tick: Tick
    sim_time_ns: StampNs
    vehicles: tuple[TruePose, ...]
    targets: tuple[TrueTarget, ...]
    late_ticks: int = 0
    collisions: int = 0
    vehicle_contacts: tuple[VehicleContact, ...] = ()
    vehicle_contact_count: int = 0
    crashes: tuple[Crash, ...] = ()
    timing: tuple[AgentTiming, ...] = ()  # per agent, about once a second (empty between)
    free_agents: tuple[TrueFreeAgent, ...] = ()  # every free agent of the scenario, in order
    fence_violations: int = 0  # true body centres inside a keep-out zone, per physics sub-step


MAX_CONTACTS_LISTED = 100


class InjectFault(msgspec.Struct, frozen=True, kw_only=True):
    """The operator injects a fault at run time (`swarm fault inject`).

    relative: the fault's at_s counts from the sim time at which the sim receives it.
    """

    header: Header
    fault: FaultSpec
    relative: bool = True


class FaultRefusal(msgspec.Struct, frozen=True, kw_only=True):
    """An injected fault the sim refused, and why (an unknown vehicle, a kidnap off the map).

    sender / seq: the refused InjectFault's header, so that its sender finds its answer.
    """

    sender: str
    seq: int
    fault: FaultSpec
    reason: str


class FaultList(msgspec.Struct, frozen=True, kw_only=True):
    """The sim's faults, scheduled and injected, and which are in force now.

    refused: the newest MAX_REFUSALS_LISTED injections the sim refused, oldest first.
    """

    header: Header
    faults: tuple[FaultSpec, ...]
    active: tuple[bool, ...]
    refused: tuple[FaultRefusal, ...] = ()


MAX_REFUSALS_LISTED = 20

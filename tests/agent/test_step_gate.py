"""The agent's lockstep step gate (agent/process.py StepGate): a step waits for what its
Sensors name, so that its inbox is the same whatever the order the threads hand it over."""

from __future__ import annotations

from agent.process import WAIT_FOR_CENTRAL_S, StepGate
from messages.header import Header
from messages.sim import Sensors
from messages.transport import Inbound
from messages.vehicle import Intent


def _sensors(intent_seqs: dict[int, int]) -> Inbound:
    reading = Sensors(
        header=Header(stamp_ns=50_000_000, sender="sim/0", seq=1),
        tick=1,
        vehicle_id=1,
        wheel_left_radps=0.0,
        wheel_right_radps=0.0,
        intent_seqs=intent_seqs,
    )
    return Inbound("sensors", reading, 0.0)


def _intent(vehicle_id: int, seq: int) -> Inbound:
    intent = Intent(
        header=Header(stamp_ns=0, sender=f"agent/{vehicle_id}", seq=seq),
        vehicle_id=vehicle_id,
        position_m=(0.0, 0.0, 0.0),
        velocity_mps=(0.0, 0.0, 0.0),
        carrot_m=(0.0, 0.0, 0.0),
    )
    return Inbound("intent", intent, 0.0)


def test_a_step_waits_for_the_neighbours_intents_its_sensors_name() -> None:
    gate = StepGate()
    assert gate.offer([_intent(2, 3), _sensors({2: 4, 3: 0})], 0.0, link_stopped=False) == []
    assert gate.offer([_intent(3, 0)], 0.01, link_stopped=False) == []  # 2's seq 4 is missing
    inbox = gate.offer([_intent(2, 4)], 0.02, link_stopped=False)
    kinds = [(type(i.message).__name__, i.message.header.seq) for i in inbox]
    assert kinds == [("Intent", 3), ("Sensors", 1), ("Intent", 0), ("Intent", 4)]


def test_a_neighbour_that_never_sends_holds_the_step_only_so_long() -> None:
    gate = StepGate()
    assert gate.offer([_sensors({2: 4})], 0.0, link_stopped=False) == []
    assert gate.offer([], WAIT_FOR_CENTRAL_S / 2, link_stopped=False) == []
    inbox = gate.offer([], WAIT_FOR_CENTRAL_S + 0.01, link_stopped=False)
    assert [type(i.message).__name__ for i in inbox] == ["Sensors"]


def test_the_intent_published_is_kept_for_the_actuation() -> None:
    gate = StepGate()
    gate.note_published(_intent(1, 7).message)
    assert gate.published[Intent] == 7


def test_what_never_came_is_waited_for_once() -> None:
    """After a freeze the samples queued meanwhile are gone: the first step waits its
    WAIT_FOR_CENTRAL_S, the next ones naming the same seqs do not wait again."""
    gate = StepGate()
    assert gate.offer([_sensors({2: 4})], 0.0, link_stopped=False) == []
    assert len(gate.offer([], WAIT_FOR_CENTRAL_S + 0.01, link_stopped=False)) == 1
    assert len(gate.offer([_sensors({2: 4})], 1.0, link_stopped=False)) == 1  # at once
    assert gate.offer([_sensors({2: 5})], 1.1, link_stopped=False) == []  # a new one waits

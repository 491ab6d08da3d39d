"""`swarm drive`'s keys to setpoints (central/drive_keys.py): each key sets its axis while it
repeats within hold_s, space stops every axis, and no key for hold_s means nothing is sent."""

from __future__ import annotations

import pytest

from central.drive_keys import DriveRates, Keyboard, Setpoint

RATES = DriveRates(forward_mps=0.2, yaw_rate_radps=1.0, climb_mps=0.5, hold_s=0.5)


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("w", Setpoint(forward_mps=0.2)),
        ("s", Setpoint(forward_mps=-0.2)),
        ("a", Setpoint(yaw_rate_radps=1.0)),
        ("d", Setpoint(yaw_rate_radps=-1.0)),
        ("r", Setpoint(climb_mps=0.5)),
        ("f", Setpoint(climb_mps=-0.5)),
        ("W", Setpoint(forward_mps=0.2)),  # caps lock on
        (" ", Setpoint()),
    ],
)
def test_each_key_sets_its_axis(key: str, expected: Setpoint) -> None:
    keyboard = Keyboard(RATES)
    assert keyboard.press(key, 1.0)
    assert keyboard.setpoint(1.0) == expected


def test_no_key_sends_nothing_and_an_unknown_key_is_ignored() -> None:
    keyboard = Keyboard(RATES)
    assert keyboard.setpoint(0.0) is None
    assert not keyboard.press("x", 0.0)
    assert keyboard.setpoint(0.0) is None


def test_a_repeating_key_holds_its_axis_and_stopping_ends_the_setpoints() -> None:
    keyboard = Keyboard(RATES)
    for i in range(10):  # w held down: the terminal repeats it every 0.1 s
        keyboard.press("w", 0.1 * i)
    assert keyboard.setpoint(0.9 + RATES.hold_s) == Setpoint(forward_mps=0.2)
    assert keyboard.setpoint(0.9 + RATES.hold_s + 0.01) is None  # released: nothing is sent


def test_two_axes_combine_and_a_stale_one_falls_to_zero() -> None:
    keyboard = Keyboard(RATES)
    keyboard.press("w", 0.0)
    keyboard.press("a", 0.3)
    assert keyboard.setpoint(0.4) == Setpoint(forward_mps=0.2, yaw_rate_radps=1.0)
    assert keyboard.setpoint(0.7) == Setpoint(yaw_rate_radps=1.0)  # w is 0.7 s old


def test_space_stops_every_axis() -> None:
    keyboard = Keyboard(RATES)
    keyboard.press("w", 0.0)
    keyboard.press("d", 0.0)
    keyboard.press(" ", 0.1)
    assert keyboard.setpoint(0.2) == Setpoint()

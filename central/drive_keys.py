"""`swarm drive`'s keyboard: keys to a manual setpoint (forward speed, yaw rate, climb).

w / s: forward / back at the forward speed; a / d: turn left / right at the yaw rate; r / f:
climb / descend (quadrotors); space: stop (zero on every axis); q: quit. Each axis holds the
value of its newest key while that key came within `hold_s`, then falls to 0: a key held down
repeats (the terminal's auto-repeat), so its axis stays set while it is held; w then a drives
forward and turns. Once no key has come for `hold_s` there is no setpoint at all (None): the
CLI sends nothing, and the vehicle's own dead-man holds it.
Pure: no terminal, no transport, no clock (now_s is passed in).
"""

from __future__ import annotations

from dataclasses import dataclass, field

QUIT, STOP = "q", " "
AXES = ("forward", "yaw", "climb")
KEYS: dict[str, tuple[str, float]] = {  # key -> (axis, sign)
    "w": ("forward", 1.0),
    "s": ("forward", -1.0),
    "a": ("yaw", 1.0),  # CCW: to the left
    "d": ("yaw", -1.0),
    "r": ("climb", 1.0),
    "f": ("climb", -1.0),
}
HELP = "keys: w/s forward/back, a/d turn left/right, r/f climb/descend, space stop, q quit"


@dataclass(frozen=True)
class DriveRates:
    """What one key asks: forward speed (m/s), yaw rate (rad/s), climb (m/s); hold_s: how long
    (s) a key's value stands without a repeat."""

    forward_mps: float
    yaw_rate_radps: float
    climb_mps: float
    hold_s: float


@dataclass(frozen=True)
class Setpoint:
    """forward_mps (m/s, along the heading), yaw_rate_radps (rad/s, CCW), climb_mps (m/s, up)."""

    forward_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    climb_mps: float = 0.0


@dataclass
class Keyboard:
    """The newest value and key time (s) per axis; last_key_s: the newest key of any kind."""

    rates: DriveRates
    values: dict[str, float] = field(default_factory=lambda: dict.fromkeys(AXES, 0.0))
    stamps: dict[str, float] = field(default_factory=dict)
    last_key_s: float | None = None

    def press(self, key: str, now_s: float) -> bool:
        """Take one key at now_s (s); False for a key that means nothing (ignored)."""
        key = key.lower()
        if key == STOP:
            self.values = dict.fromkeys(AXES, 0.0)
            self.stamps = dict.fromkeys(AXES, now_s)
        elif key in KEYS:
            axis, sign = KEYS[key]
            self.values[axis], self.stamps[axis] = sign * self._rate(axis), now_s
        else:
            return False
        self.last_key_s = now_s
        return True

    def setpoint(self, now_s: float) -> Setpoint | None:
        """What to send at now_s (s): None once no key has come for hold_s."""
        if self.last_key_s is None or now_s - self.last_key_s > self.rates.hold_s:
            return None
        fresh = {
            axis: self.values[axis]
            if now_s - self.stamps.get(axis, -float("inf")) <= self.rates.hold_s
            else 0.0
            for axis in AXES
        }
        return Setpoint(fresh["forward"], fresh["yaw"], fresh["climb"])

    def _rate(self, axis: str) -> float:
        rates = self.rates
        return {
            "forward": rates.forward_mps,
            "yaw": rates.yaw_rate_radps,
            "climb": rates.climb_mps,
        }[axis]

"""Is the vehicle link silent? The judge of the agent's failsafe (motors off), on the wall
clock.

A vehicle's readings come at a steady pace (the sim's 20 Hz, an autopilot's telemetry): none
for link_timeout_s means the link or the vehicle is gone, and the motors are stopped. But a
simulated vehicle whose sim falls behind real time (an overloaded sim on a small machine: the
64-agent real-time city ran at 0.1 x) sends its readings further apart though nothing is
wrong: the world it simulates is as slow. Stopping the motors between two of them stopped the
vehicle for good, since its newest command was the stop whenever its next tick came (10,828
failsafes in one run, no target reached in 48 s of sim time). So silence is judged against
the link's own recent pace: the timeout is the longer of link_timeout_s and PACE_INTERVALS
times the median of the last WINDOW intervals between readings, at most MAX_TIMEOUT_S. A link
that goes silent still trips it, after PACE_INTERVALS of its recent intervals at most. Pure:
the shell gives the times (time.monotonic(), s).
"""

from __future__ import annotations

import statistics
from collections import deque

PACE_INTERVALS = 3.0  # silent for three of its own recent intervals: not one slow tick
WINDOW = 20  # intervals kept: a second of a 20 Hz link, a few seconds of a slow sim
MAX_TIMEOUT_S = 5.0  # however slow the link was, a silence this long stops the motors


class LinkWatch:
    """link_timeout_s: the silence that trips the failsafe on a link at full pace, s."""

    def __init__(self, link_timeout_s: float, now_s: float) -> None:
        self.link_timeout_s = link_timeout_s
        self.last_s = now_s
        self._intervals: deque[float] = deque(maxlen=WINDOW)
        self._heard = False

    def heard(self, now_s: float) -> None:
        """A reading came at now_s."""
        if self._heard:
            self._intervals.append(max(0.0, now_s - self.last_s))
        self.last_s, self._heard = now_s, True

    def timeout_s(self) -> float:
        """The silence (s) that counts as a lost link now."""
        pace_s = statistics.median(self._intervals) if self._intervals else 0.0
        return min(max(self.link_timeout_s, PACE_INTERVALS * pace_s), MAX_TIMEOUT_S)

    def silent(self, now_s: float) -> bool:
        """No reading for longer than timeout_s() at now_s."""
        return now_s - self.last_s > self.timeout_s()

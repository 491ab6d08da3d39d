"""The order of a run's events in its summary: by sim time, and those of one instant from
several publishers in one order whatever their arrival (lockstep: one seed, one summary)."""

from __future__ import annotations

import math
import re

_EVENT_TIME = re.compile(r"\s*(-?\d+\.\d+) s  ")
# events of one instant from several publishers, in one order whatever their arrival: the
# sim's truth first, then central's decisions, the vehicles' arrivals, targets reached, health
_EVENT_RANKS = (("appears", 0), ("CONTACT", 0), ("CRASH", 0), (" at target ", 2), (" reached", 3))


def _event_key(indexed: tuple[int, str]) -> tuple[float, int, str, int]:
    index, text = indexed
    match = _EVENT_TIME.match(text)
    t_s = float(match.group(1)) if match else math.inf
    if " health " in text:
        return (t_s, 4, text, index)
    rank = next((r for word, r in _EVENT_RANKS if word in text), 1)
    return (t_s, rank, text if rank >= 2 else "", index)  # one publisher's: as they came


def ordered_events(events: list[str]) -> list[str]:
    """The run's events by sim time, those of one instant in a fixed order (see above)."""
    return [text for _i, text in sorted(enumerate(events), key=_event_key)]

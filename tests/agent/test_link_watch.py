"""The failsafe's judge of a silent vehicle link (agent/health/link_watch.py): a link at full
pace trips after link_timeout_s; a slow sim's readings, far apart but steady, do not trip it
between two of them; a slow link that goes silent trips after PACE_INTERVALS of its own
intervals, and never later than MAX_TIMEOUT_S."""

from __future__ import annotations

import pytest

from agent.health.link_watch import MAX_TIMEOUT_S, PACE_INTERVALS, LinkWatch

TIMEOUT_S = 1.0  # AgentConfig.link_timeout_s


def fed(interval_s: float, count: int) -> tuple[LinkWatch, float]:
    watch, t = LinkWatch(TIMEOUT_S, 0.0), 0.0
    for i in range(count):
        t += interval_s
        if i >= 2:  # once one interval is known: not silent just before each reading
            assert not watch.silent(t - 1e-9)
        watch.heard(t)
    return watch, t


def test_a_link_at_full_pace_trips_after_the_timeout() -> None:
    watch, t = fed(0.05, 100)  # the sim's 20 Hz
    assert not watch.silent(t + TIMEOUT_S - 0.01)
    assert watch.silent(t + TIMEOUT_S + 0.01)


def test_a_slow_sims_readings_do_not_trip_it_between_them() -> None:
    """1.2 s between readings (a sim at 0.04 x of a 20 Hz tick): the old fixed 1 s timeout
    stopped the motors before every one of them."""
    watch, t = fed(1.2, 40)
    assert not watch.silent(t + 1.19)
    assert watch.silent(t + PACE_INTERVALS * 1.2 + 0.01)  # it does go silent, then trips


def test_no_pace_ever_delays_it_past_the_cap() -> None:
    watch, t = fed(4.0, 30)
    assert watch.silent(t + MAX_TIMEOUT_S + 0.01)


def test_before_any_interval_the_timeout_is_the_configured_one() -> None:
    watch = LinkWatch(TIMEOUT_S, 10.0)
    assert watch.timeout_s() == pytest.approx(TIMEOUT_S)
    assert watch.silent(10.0 + TIMEOUT_S + 0.01)


def test_one_long_gap_among_fast_readings_does_not_slow_the_judge() -> None:
    watch, t = fed(0.05, 30)
    t += 0.9
    watch.heard(t)  # one late reading: the median pace is still 20 Hz
    assert watch.timeout_s() == pytest.approx(TIMEOUT_S)

"""The follow test (tests/sim/test_follow_batch.py) over seeds: each seed changes the free
agent's arcs. Prints the figures per seed and asserts the same bounds. Deselected by default
(marker `campaign`)."""

from __future__ import annotations

import pytest

from tests.sim.follow_run import BODY_RADIUS_M, run_follow
from tests.sim.test_follow_batch import MAX_ERROR_M, MEAN_ERROR_M, SETTLE_S, SIM_S, UNSEEN_S

pytestmark = pytest.mark.campaign
SEEDS = range(1, 11)


def test_follow_over_seeds() -> None:
    failed = []
    for seed in SEEDS:
        f = run_follow(seed, SIM_S, SETTLE_S)
        print(
            f"seed {seed}: follower {f.follower}, mean {f.mean_error_m:.3f} m, max "
            f"{f.max_error_m:.3f} m, closest D {f.min_distance_m:.2f} m, contacts "
            f"{f.collisions}/{f.vehicle_contacts}/{f.crashes}, unseen {f.longest_unseen_s:.2f} s"
        )
        ok = (
            f.mean_error_m <= MEAN_ERROR_M
            and f.max_error_m <= MAX_ERROR_M
            and f.collisions == f.vehicle_contacts == f.crashes == 0
            and f.min_distance_m > 2 * BODY_RADIUS_M
            and f.longest_unseen_s <= UNSEEN_S
        )
        if not ok:
            failed.append(seed)
    assert not failed, f"seeds out of bounds: {failed}"

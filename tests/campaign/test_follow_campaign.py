"""The follow test (tests/sim/test_follow_batch.py) over seeds: each seed changes the free
agent's arcs. Prints the figures per seed and asserts the same bounds. Deselected by default
(marker `campaign`)."""

from __future__ import annotations

import pytest

from tests.sim.follow_run import BODY_RADIUS_M, run_follow
from tests.sim.test_follow_batch import MAX_ERROR_M, MEAN_ERROR_M, SETTLE_S, SIM_S, UNSEEN_S

pytestmark = [pytest.mark.campaign, pytest.mark.timeout(1800)]  # one 120 s run: 10-60 s wall


@pytest.mark.parametrize("seed", range(1, 11))
def test_follow_over_seeds(seed: int) -> None:
    f = run_follow(seed, SIM_S, SETTLE_S)
    print(
        f"seed {seed}: follower {f.follower}, mean {f.mean_error_m:.3f} m, max "
        f"{f.max_error_m:.3f} m, closest D {f.min_distance_m:.2f} m, contacts "
        f"{f.collisions}/{f.vehicle_contacts}/{f.crashes}, unseen {f.longest_unseen_s:.2f} s"
    )
    assert f.mean_error_m <= MEAN_ERROR_M
    assert f.max_error_m <= MAX_ERROR_M
    assert f.collisions == f.vehicle_contacts == f.crashes == 0
    assert f.min_distance_m > 2 * BODY_RADIUS_M
    assert f.longest_unseen_s <= UNSEEN_S

"""The Avoider contract (agent/avoidance/types.py), run over every implementation.

Oracles: the contract's own bounds (params), the caller's is_free, and a second instance fed
the same calls (determinism).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from agent.avoidance import AvoidanceParams, Avoider, Drca, Neighbour, NoAvoidance, OwnVehicle
from agent.avoidance.geometry import path_frame

PARAMS = AvoidanceParams(max_speed_mps=0.3, max_lateral_offset_m=0.25, drop_after_s=1.0)
IMPLEMENTATIONS: dict[str, Callable[[], Avoider]] = {
    "drca": lambda: Drca(PARAMS),
    "none": lambda: NoAvoidance(PARAMS),
}


def _encounters(dim: int, count: int, seed: int):
    """Seeded random calls: own state, carrot 0.3 m ahead, neighbours, preferred speed."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        position = rng.uniform(-1, 1, dim)
        heading = rng.normal(size=dim)
        heading /= np.linalg.norm(heading)
        own = OwnVehicle(0, position, rng.uniform(-0.3, 0.3, dim), int(rng.integers(2)))
        neighbours = [
            Neighbour(
                j + 1,
                position + rng.uniform(-0.8, 0.8, dim),
                rng.uniform(-0.3, 0.3, dim),
                stamp_s=k * 0.1 - float(rng.uniform(0, 0.5)),
                priority=int(rng.integers(2)),
                stuck=bool(rng.random() < 0.2),
            )
            for j in range(int(rng.integers(0, 6)))
        ]
        yield own, position + 0.3 * heading, float(rng.uniform(0, 0.5)), neighbours, k * 0.1


@pytest.mark.parametrize("name", IMPLEMENTATIONS)
@pytest.mark.parametrize("dim", [2, 3])
def test_outputs_stay_within_the_limits(name: str, dim: int) -> None:
    avoider = IMPLEMENTATIONS[name]()

    # Free space: everything but a slab x in [0.2, 0.4]; checked for every moved carrot.
    def is_free(q: np.ndarray) -> bool:
        return not 0.2 <= q[0] <= 0.4

    for own, carrot, preferred, neighbours, now in _encounters(dim, 120, seed=dim):
        result = avoider.step(own, carrot, preferred, neighbours, now, is_free)
        assert result.carrot_m.shape == carrot.shape and np.all(np.isfinite(result.carrot_m))
        assert 0.0 <= result.speed_mps <= min(preferred, PARAMS.max_speed_mps) + 1e-12
        lateral = path_frame(carrot - own.position_m) @ (result.carrot_m - carrot)
        assert np.linalg.norm(lateral) <= PARAMS.max_lateral_offset_m + 1e-9
        if not np.array_equal(result.carrot_m, carrot):
            assert is_free(result.carrot_m)
            assert result.active
        assert set(result.conflicts) <= {n.vehicle_id for n in neighbours}


@pytest.mark.parametrize("name", IMPLEMENTATIONS)
def test_alone_or_with_dropped_neighbours_it_passes_through(name: str) -> None:
    avoider = IMPLEMENTATIONS[name]()
    own = OwnVehicle(0, np.zeros(2), np.array([0.3, 0.0]))
    carrot = np.array([0.3, 0.0])
    old = Neighbour(1, np.array([0.5, 0.0]), np.array([-0.3, 0.0]), stamp_s=0.0)
    for neighbours in ([], [old]):
        result = avoider.step(own, carrot, 0.5, neighbours, now_s=5.0)  # old is 5 s > 1 s old
        assert np.array_equal(result.carrot_m, carrot)
        assert result.speed_mps == PARAMS.max_speed_mps  # 0.5 preferred, clipped to the max
        assert not result.active and result.conflicts == ()


@pytest.mark.parametrize("name", IMPLEMENTATIONS)
def test_deterministic(name: str) -> None:
    first, second = IMPLEMENTATIONS[name](), IMPLEMENTATIONS[name]()
    for call in _encounters(2, 60, seed=11):
        a, b = first.step(*call), second.step(*call)
        assert np.array_equal(a.carrot_m, b.carrot_m) and a.speed_mps == b.speed_mps
        assert (a.conflicts, a.active, a.stuck) == (b.conflicts, b.active, b.stuck)


def test_only_drca_reacts_to_a_head_on_neighbour() -> None:
    """The contract test can tell the two apart: one avoids, the pass-through does not."""
    own = OwnVehicle(0, np.zeros(2), np.array([0.3, 0.0]))
    ahead = Neighbour(1, np.array([0.8, 0.0]), np.array([-0.3, 0.0]), stamp_s=0.0)
    carrot = np.array([0.3, 0.0])
    drca = Drca(PARAMS).step(own, carrot, 0.3, [ahead], 0.0)
    none = NoAvoidance(PARAMS).step(own, carrot, 0.3, [ahead], 0.0)
    assert drca.active and drca.conflicts == (1,)
    assert not none.active

"""Tests of voxel volumes: geometry, boxes, floor and ceiling, and inflation by brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from agent.planning.voxel import (
    VoxelGrid,
    VoxelSpec,
    add_floor_and_ceiling,
    inflate_obstacles_3d,
    rasterize_boxes_3d,
)

SPEC = VoxelSpec(origin_x_m=-1.0, origin_y_m=2.0, origin_z_m=0.5, cell_m=0.25, nx=7, ny=5, nz=3)


def _centres(spec: VoxelSpec) -> np.ndarray:
    """(nz, ny, nx, 3) world centres, by voxel_to_world itself."""
    return np.array(
        [
            [[spec.voxel_to_world(iz, iy, ix) for ix in range(spec.nx)] for iy in range(spec.ny)]
            for iz in range(spec.nz)
        ]
    )


@pytest.mark.parametrize(
    "fields",
    [(0.0, 0.0, 0.0, 0.0, 1, 1, 1), (0.0, 0.0, 0.0, -1.0, 1, 1, 1), (0.0, 0.0, 0.0, 1.0, 1, 0, 1)],
)
def test_spec_rejects_bad_geometry(fields: tuple) -> None:
    with pytest.raises(ValueError):
        VoxelSpec(*fields)


def test_world_and_voxel_round_trip() -> None:
    assert SPEC.shape == (3, 5, 7)
    rng = np.random.default_rng(0)
    for iz, iy, ix in itertools.product(range(-1, 4), range(-1, 6), range(-1, 8)):
        centre = SPEC.voxel_to_world(iz, iy, ix)
        assert SPEC.world_to_voxel(*centre) == (iz, iy, ix)
        # any point strictly inside the voxel maps back to it
        inside = np.array(centre) + rng.uniform(-0.49, 0.49, 3) * SPEC.cell_m
        assert SPEC.world_to_voxel(*inside) == (iz, iy, ix)
        assert SPEC.in_bounds(iz, iy, ix) == (0 <= iz < 3 and 0 <= iy < 5 and 0 <= ix < 7)
    assert SPEC.voxel_to_world(0, 0, 0) == (-0.875, 2.125, 0.625)
    assert SPEC.world_to_voxel(-1.0, 2.0, 0.5) == (0, 0, 0)  # the origin is in voxel 0
    assert SPEC.world_to_voxel(-1.0001, 2.0, 0.5) == (0, 0, -1)


def test_covering() -> None:
    spec = VoxelSpec.covering(1.1, 0.7, 0.05, 0.1, origin_z_m=-2.0)
    assert (spec.nx, spec.ny, spec.nz) == (11, 7, 1)
    assert spec.origin_z_m == -2.0 and spec.origin_x_m == 0.0
    assert VoxelSpec.covering(1.15, 0.0, 3.0, 0.5).shape == (6, 1, 3)


def test_rasterize_boxes_matches_centres_inside() -> None:
    centres = _centres(SPEC)
    rng = np.random.default_rng(1)
    for _ in range(20):
        corner_a = rng.uniform([-1.5, 1.5, 0.0], [1.0, 3.5, 1.5])
        corner_b = rng.uniform([-1.5, 1.5, 0.0], [1.0, 3.5, 1.5])
        box = (*corner_a, *corner_b)  # bounds in any order
        low, high = np.minimum(corner_a, corner_b), np.maximum(corner_a, corner_b)
        expected = np.all((centres >= low) & (centres <= high), axis=-1)
        assert np.array_equal(rasterize_boxes_3d(SPEC, [box]), expected)
    assert rasterize_boxes_3d(SPEC, []).shape == (3, 5, 7)


def test_a_box_edge_through_centres_is_inclusive() -> None:
    # x from the centre of column 1 to that of column 2, y and z through one centre each.
    box = (-0.625, 2.375, 0.875, -0.375, 2.375, 0.875)
    blocked = rasterize_boxes_3d(SPEC, [box])
    assert np.argwhere(blocked).tolist() == [[1, 1, 1], [1, 1, 2]]


def test_floor_and_ceiling() -> None:
    zs = _centres(SPEC)[..., 2]  # 0.625, 0.875, 1.125
    raw = np.zeros(SPEC.shape, dtype=bool)
    raw[1, 2, 3] = True
    for floor_m, ceiling_m in [(0.7, 1.0), (0.875, 0.875), (None, 1.0), (0.7, None), (None, None)]:
        below = zs < floor_m if floor_m is not None else np.zeros_like(raw)
        above = zs > ceiling_m if ceiling_m is not None else np.zeros_like(raw)
        result = add_floor_and_ceiling(raw, SPEC, floor_m, ceiling_m)
        assert np.array_equal(result, raw | below | above)
    assert raw.sum() == 1  # the input is not modified


def _brute_inflation(blocked: np.ndarray, radius_m: float, cell_m: float, border: bool):
    """Blocked where any blocked voxel centre (or outside voxel, with border) is within reach."""
    nz, ny, nx = blocked.shape
    sources = np.argwhere(blocked).tolist()
    if border:
        sources += [
            [z, y, x]
            for z, y, x in itertools.product(
                range(-1, nz + 1), range(-1, ny + 1), range(-1, nx + 1)
            )
            if not (0 <= z < nz and 0 <= y < ny and 0 <= x < nx)
        ]
    result = np.zeros(blocked.shape, dtype=bool)
    if not sources:
        return result
    points = np.array(sources, dtype=float)
    for cell in itertools.product(range(nz), range(ny), range(nx)):
        distance_m = np.sqrt(((points - np.array(cell)) ** 2).sum(axis=1)).min() * cell_m
        result[cell] = distance_m <= radius_m + 1e-9
    return result


@pytest.mark.parametrize("seed", range(12))
def test_inflation_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(int(n) for n in rng.integers(1, 8, size=3))
    blocked = rng.random(shape) < rng.uniform(0.0, 0.15)
    cell_m = 0.5
    # exact multiples of the cell and of the diagonals, and values in between
    radius_m = float(rng.choice([0.0, 0.5, 0.5 * np.sqrt(2), 0.5 * np.sqrt(3), 0.8, 1.0, 1.3]))
    for border in (True, False):
        expected = _brute_inflation(blocked, radius_m, cell_m, border)
        assert np.array_equal(inflate_obstacles_3d(blocked, radius_m, cell_m, border), expected)


def test_inflation_of_an_empty_volume() -> None:
    empty = np.zeros((3, 4, 5), dtype=bool)
    assert not inflate_obstacles_3d(empty, 1.0, 0.5, border_blocked=False).any()
    assert inflate_obstacles_3d(empty, 0.0, 0.5).sum() == 0
    # radius one voxel: only the inner 1 x 2 x 3 stays free
    assert inflate_obstacles_3d(empty, 0.5, 0.5).sum() == 3 * 4 * 5 - 1 * 2 * 3
    with pytest.raises(ValueError, match="3D"):
        inflate_obstacles_3d(np.zeros((3, 3), dtype=bool), 1.0, 0.5)


def test_voxel_grid_from_boxes() -> None:
    spec = VoxelSpec.covering(4.0, 3.0, 3.0, 0.5)
    box = (1.0, 1.0, 0.0, 2.0, 2.0, 1.0)
    grid = VoxelGrid.from_boxes(spec, [box], 0.5, floor_m=0.5, ceiling_m=2.5)
    expected = add_floor_and_ceiling(rasterize_boxes_3d(spec, [box]), spec, 0.5, 2.5)
    assert np.array_equal(grid.blocked, expected)
    assert grid.blocked[0].all() and grid.blocked[5].all()  # centres 0.25 m and 2.75 m
    assert np.array_equal(grid.inflated, inflate_obstacles_3d(expected, 0.5, 0.5))
    assert (grid.inflated >= grid.blocked).all()
    open_sides = VoxelGrid.from_boxes(spec, [], 0.5, border_blocked=False)
    assert not open_sides.inflated.any()

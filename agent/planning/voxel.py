"""Voxel maps for 3D path planning: the C-space cell decomposition of paper section IV.B.

Conventions: world frame x/y/z in metres, z up. A volume is indexed ``[iz, iy, ix]``: ix runs
along +x, iy along +y, iz along +z, so voxel (0, 0, 0) is the lowest, lower-left voxel, whose
lowest corner is the volume origin. Boolean maps are ``True`` where a voxel is blocked. This is
the 3D counterpart of ``grid.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agent.planning.grid import inflate_obstacles

# Slack on "distance <= radius" comparisons so that a radius that is an exact multiple of the
# cell size is not lost to floating-point rounding (units: cells).
_DISTANCE_SLACK_CELLS = 1e-9

Box3D = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class VoxelSpec:
    """Geometry of a regular voxel volume in the world frame.

    origin_x_m, origin_y_m, origin_z_m: world position of the volume's lowest corner, metres.
    cell_m: side length of a cubic voxel, metres (> 0).
    nx, ny, nz: number of voxels along +x, +y and +z (all >= 1); arrays are (nz, ny, nx).
    """

    origin_x_m: float
    origin_y_m: float
    origin_z_m: float
    cell_m: float
    nx: int
    ny: int
    nz: int

    def __post_init__(self) -> None:
        if not self.cell_m > 0.0:
            raise ValueError(f"cell_m must be > 0, got {self.cell_m}")
        if self.nx < 1 or self.ny < 1 or self.nz < 1:
            raise ValueError(
                f"nx, ny and nz must be >= 1, got {self.nx}x{self.ny}x{self.nz} (x, y, z)"
            )

    @property
    def shape(self) -> tuple[int, int, int]:
        """Array shape of a map on this volume: (nz, ny, nx)."""
        return self.nz, self.ny, self.nx

    def world_to_voxel(self, x_m: float, y_m: float, z_m: float) -> tuple[int, int, int]:
        """(iz, iy, ix) of the voxel containing the world point (floor); may be out of bounds."""
        ix = math.floor((x_m - self.origin_x_m) / self.cell_m)
        iy = math.floor((y_m - self.origin_y_m) / self.cell_m)
        iz = math.floor((z_m - self.origin_z_m) / self.cell_m)
        return iz, iy, ix

    def voxel_to_world(self, iz: int, iy: int, ix: int) -> tuple[float, float, float]:
        """World (x_m, y_m, z_m) of the centre of voxel (iz, iy, ix)."""
        return (
            self.origin_x_m + (ix + 0.5) * self.cell_m,
            self.origin_y_m + (iy + 0.5) * self.cell_m,
            self.origin_z_m + (iz + 0.5) * self.cell_m,
        )

    def in_bounds(self, iz: int, iy: int, ix: int) -> bool:
        """True if (iz, iy, ix) is a voxel of this volume."""
        return 0 <= iz < self.nz and 0 <= iy < self.ny and 0 <= ix < self.nx

    @staticmethod
    def covering(
        width_m: float,
        depth_m: float,
        height_m: float,
        cell_m: float,
        origin_x_m: float = 0.0,
        origin_y_m: float = 0.0,
        origin_z_m: float = 0.0,
    ) -> VoxelSpec:
        """Smallest volume of cell_m voxels covering width_m (x) by depth_m (y) by height_m (z)."""
        # The slack keeps e.g. 1.1 m / 0.1 m (= 11.000000000000002) at 11 voxels.
        nx = max(1, math.ceil(width_m / cell_m - _DISTANCE_SLACK_CELLS))
        ny = max(1, math.ceil(depth_m / cell_m - _DISTANCE_SLACK_CELLS))
        nz = max(1, math.ceil(height_m / cell_m - _DISTANCE_SLACK_CELLS))
        return VoxelSpec(origin_x_m, origin_y_m, origin_z_m, cell_m, nx, ny, nz)


def voxel_centres(spec: VoxelSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World x (nx,), y (ny,) and z (nz,) of the voxel centres along each axis, metres."""
    xs = spec.origin_x_m + (np.arange(spec.nx) + 0.5) * spec.cell_m
    ys = spec.origin_y_m + (np.arange(spec.ny) + 0.5) * spec.cell_m
    zs = spec.origin_z_m + (np.arange(spec.nz) + 0.5) * spec.cell_m
    return xs, ys, zs


def rasterize_boxes_3d(spec: VoxelSpec, boxes: Sequence[Box3D]) -> np.ndarray:
    """Bool map (nz, ny, nx), True where a voxel centre lies inside a box (boundary included).

    boxes are axis-aligned ``(xmin_m, ymin_m, zmin_m, xmax_m, ymax_m, zmax_m)`` in the world
    frame; swapped bounds are accepted.
    """
    blocked = np.zeros(spec.shape, dtype=bool)
    xs, ys, zs = voxel_centres(spec)
    for x_a, y_a, z_a, x_b, y_b, z_b in boxes:
        in_x = (xs >= min(x_a, x_b)) & (xs <= max(x_a, x_b))
        in_y = (ys >= min(y_a, y_b)) & (ys <= max(y_a, y_b))
        in_z = (zs >= min(z_a, z_b)) & (zs <= max(z_a, z_b))
        blocked |= in_z[:, None, None] & in_y[None, :, None] & in_x[None, None, :]
    return blocked


def add_floor_and_ceiling(
    blocked: np.ndarray, spec: VoxelSpec, floor_m: float | None, ceiling_m: float | None
) -> np.ndarray:
    """A copy of blocked (nz, ny, nx) with every voxel whose centre z is below floor_m or above
    ceiling_m (world z, metres; strict comparisons) also blocked. None means no such limit."""
    result = np.array(blocked, dtype=bool, copy=True)
    _, _, zs = voxel_centres(spec)
    if floor_m is not None:
        result[zs < floor_m] = True
    if ceiling_m is not None:
        result[zs > ceiling_m] = True
    return result


def inflate_obstacles_3d(
    blocked: np.ndarray, radius_m: float, cell_m: float, border_blocked: bool = True
) -> np.ndarray:
    """Grow obstacles by radius_m: True where a voxel centre is within radius_m of a blocked one.

    Distances are Euclidean between voxel centres (voxels * cell_m), the comparison inclusive.
    With border_blocked, every voxel outside the volume counts as blocked, so voxels within
    radius_m of any face of the volume are blocked too. Returns a new bool array (nz, ny, nx).
    """
    source = np.asarray(blocked, dtype=bool)
    if source.ndim != 3:
        raise ValueError(f"blocked must be a 3D (nz, ny, nx) array, got shape {source.shape}")
    return inflate_obstacles(source, radius_m, cell_m, border_blocked)


@dataclass(eq=False)
class VoxelGrid:
    """A 3D planning map: raw obstacles and their inflation, on one volume (compared by identity).

    spec: the volume geometry.
    blocked: raw obstacles (boxes, and the floor and ceiling if given), bool (nz, ny, nx).
    inflated: the planning map, bool (nz, ny, nx): obstacles grown by the vehicle's clearance.
    """

    spec: VoxelSpec
    blocked: np.ndarray
    inflated: np.ndarray

    @classmethod
    def from_boxes(
        cls,
        spec: VoxelSpec,
        boxes: Sequence[Box3D],
        inflation_radius_m: float,
        floor_m: float | None = None,
        ceiling_m: float | None = None,
        border_blocked: bool = True,
    ) -> VoxelGrid:
        """Map of axis-aligned boxes (xmin_m, ymin_m, zmin_m, xmax_m, ymax_m, zmax_m), with
        voxels below floor_m / above ceiling_m (world z, m) blocked, inflated by a radius (m)."""
        blocked = add_floor_and_ceiling(rasterize_boxes_3d(spec, boxes), spec, floor_m, ceiling_m)
        inflated = inflate_obstacles_3d(blocked, inflation_radius_m, spec.cell_m, border_blocked)
        return cls(spec=spec, blocked=blocked, inflated=inflated)

"""The geofence's geometry against an independent oracle (matplotlib's Path), and the
scenario's `[geofence]` checks: each error names the field and the line.

Polygons are random star-shaped ones (vertices at sorted angles around a centre: always
simple), points random over their bounding box; points closer to an edge than EDGE_M are
left out, where the even-odd rule and the oracle may differ by rounding."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from agent.planning.fence import distance_to_edges_m, points_in_polygon
from messages.fence import distance_to_boundary_m, point_in_polygon, polygon_problem
from messages.scenario import ScenarioError, load_scenario_text
from sim.launcher import validate

EDGE_M = 1e-6


def star_polygon(rng: np.random.Generator, vertices: int) -> list[tuple[float, float]]:
    """A simple polygon: vertices at sorted random angles and random radii 0.5..2 m."""
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, vertices))
    radii = rng.uniform(0.5, 2.0, vertices)
    pairs = zip(angles, radii, strict=True)
    return [(3.0 + r * math.cos(a), 3.0 + r * math.sin(a)) for a, r in pairs]


def dense_boundary(polygon: list[tuple[float, float]], step_m: float) -> np.ndarray:
    """Points along every edge, step_m apart (the oracle's distance to the boundary)."""
    out = []
    for k, (x0, y0) in enumerate(polygon):
        x1, y1 = polygon[(k + 1) % len(polygon)]
        count = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / step_m) + 1)
        t = np.linspace(0.0, 1.0, count)
        out.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
    return np.concatenate(out)


@pytest.mark.parametrize("seed", range(6))
def test_point_in_polygon_agrees_with_matplotlib(seed: int) -> None:
    rng = np.random.default_rng(seed)
    polygon = star_polygon(rng, int(rng.integers(3, 12)))
    points = rng.uniform(0.8, 5.2, (400, 2))
    far = np.array([distance_to_boundary_m(x, y, polygon) > EDGE_M for x, y in points])
    oracle = MplPath(np.array(polygon)).contains_points(points)
    ours = np.array([point_in_polygon(x, y, polygon) for x, y in points])
    vectorised = points_in_polygon(points[:, 0], points[:, 1], polygon)
    assert far.sum() > 300  # the test still tests something
    assert np.array_equal(ours[far], oracle[far])
    assert np.array_equal(vectorised[far], oracle[far])
    assert oracle.any() and not oracle.all()  # both sides of the boundary are sampled


@pytest.mark.parametrize("seed", range(3))
def test_distance_to_the_boundary_agrees_with_a_dense_sampling(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    polygon = star_polygon(rng, 7)
    points = rng.uniform(0.0, 6.0, (200, 2))
    boundary = dense_boundary(polygon, 1e-3)
    oracle = np.min(np.hypot(*(points[:, None, :] - boundary[None, :, :]).transpose(2, 0, 1)), 1)
    ours = np.array([distance_to_boundary_m(x, y, polygon) for x, y in points])
    vectorised = distance_to_edges_m(points[:, 0], points[:, 1], polygon)
    # the sampling's error is at most half its step (1e-3 / 2 m) above the true distance
    assert np.all(ours <= oracle + 1e-12) and np.all(oracle - ours <= 0.5e-3 + 1e-12)
    assert np.allclose(vectorised, ours, atol=1e-12)


@pytest.mark.parametrize(
    ("polygon", "words"),
    [
        ([(0, 0), (1, 0)], "at least 3 vertices"),
        ([(0, 0), (1, 1), (2, 2)], "no area"),
        ([(0, 0), (2, 2), (2, 0), (0, 2)], "not simple"),  # a bow tie
        ([(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)], "not simple"),  # an edge touches a vertex
    ],
)
def test_bad_polygons_are_refused(polygon: list[tuple[float, float]], words: str) -> None:
    found = polygon_problem(polygon)
    assert found is not None and words in found


def test_simple_polygons_pass_in_both_windings() -> None:
    rng = np.random.default_rng(7)
    polygon = star_polygon(rng, 9)
    assert polygon_problem(polygon) is None
    assert polygon_problem(polygon[::-1]) is None


GOOD = """name = "fence"
[map]
width_m = 7.0
height_m = 4.4
[[vehicles]]
id = 1
x_m = 1.0
y_m = 2.0
[[targets]]
id = "T1"
x_m = 6.0
y_m = 2.0
[geofence]
keep_in_m = [[0.4, 0.4], [6.6, 0.4], [6.6, 3.8], [0.4, 3.8]]
[[geofence.keep_out]]
polygon_m = [[5.0, 0.6], [5.5, 0.6], [5.5, 1.0]]
[[geofence.keep_out]]
polygon_m = [[3.5, 1.2], [4.3, 2.2], [3.5, 3.2], [2.7, 2.2]]
"""
SECOND_ZONE = "polygon_m = [[3.5, 1.2], [4.3, 2.2], [3.5, 3.2], [2.7, 2.2]]"

CASES = [
    # (what, old, new, field, words)
    ("keep-out not simple", SECOND_ZONE, "polygon_m = [[2, 1], [4, 3], [4, 1], [2, 3]]",
     "geofence.keep_out[1].polygon_m", "not simple"),
    ("keep-out off the map", SECOND_ZONE, "polygon_m = [[3, 1], [8, 1], [3, 3]]",
     "geofence.keep_out[1].polygon_m", "off the map"),
    ("keep-in of two points", "keep_in_m = [[0.4, 0.4], [6.6, 0.4], [6.6, 3.8], [0.4, 3.8]]",
     "keep_in_m = [[0.4, 0.4], [6.6, 0.4]]", "geofence.keep_in_m", "at least 3 vertices"),
    ("target in a keep-out", 'x_m = 6.0\ny_m = 2.0', 'x_m = 3.5\ny_m = 2.0', "targets[0].x_m",
     "inside geofence.keep_out[1]"),
    ("start outside the keep-in", "x_m = 1.0\ny_m = 2.0", "x_m = 0.3\ny_m = 2.0",
     "vehicles[0].x_m", "outside geofence.keep_in_m"),
    ("start close to the keep-in's edge", "x_m = 1.0\ny_m = 2.0", "x_m = 0.6\ny_m = 2.0",
     "vehicles[0].x_m", "0.20 m inside geofence.keep_in_m"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("old", "new", "field", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_impossible_fences_name_the_field_and_line(
    tmp_path: Path, old: str, new: str, field: str, words: str
) -> None:
    assert GOOD.count(old) == 1
    text = GOOD.replace(old, new)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        validate(str(path), None)
    line = text[: text.index(new)].count("\n") + 1  # the edit's first line, found here
    assert str(err.value).startswith(f"{path}: field `{field}` (line {line})"), str(err.value)
    assert words in str(err.value)


def test_the_good_fence_passes(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    validate(str(path), None)
    scenario = load_scenario_text(GOOD)
    assert scenario.geofence.keep_out_at(3.5, 2.2) == 1
    assert scenario.geofence.outside_keep_in(0.2, 2.0)


def test_a_zone_needs_a_height_band() -> None:
    text = GOOD.replace(SECOND_ZONE, SECOND_ZONE + "\nz_min_m = 3.0\nz_max_m = 1.0")
    with pytest.raises(ScenarioError, match=r"geofence.keep_out\[1\].*z_max_m > z_min_m"):
        load_scenario_text(text)

"""The MDMTSP benchmark reader (tests/bench/mdmtsp_data.py): the .dat format on a file made
here (always runs), and, on the published data when present, the distance convention of each
set settled by the published LKH-3 tours: decoded and measured under the convention, every
tour's length is the set's published best known value (Barreto to one decimal, Prodhon and
Tuzun exactly)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from central.assignment.routes import route_lengths
from tests.bench.mdmtsp_data import (
    SETS,
    best_known,
    instances,
    read_dat,
    rounded_like_table,
    routing_problem,
    tour_files,
    tour_routes,
)
from tests.oracles import data_dir

ROOT = data_dir()
FOLDER = None if ROOT is None else ROOT / "mtsp" / "mdmtsp"
needs_data = pytest.mark.skipif(
    FOLDER is None or not FOLDER.is_dir(),
    reason="no MDMTSP data: $ZENSWARM_DATA/mtsp/mdmtsp or ../shared/data/mtsp/mdmtsp",
)


def test_dat_format_round_trip(tmp_path: Path) -> None:
    """Two depots, three customers, CRLF lines, a blank line between blocks and trailing
    location-routing data, as in the published files."""
    text = "3\r\n2\r\n \r\n0 0\r\n10 0 \r\n\r\n3 4\r\n10 5\r\n0 7\r\n\r\n200\r\n10000\r\n"
    path = tmp_path / "tiny-2-f.dat"
    path.write_text(text)
    instance = read_dat(path, "Barreto")
    assert instance.name == "tiny-2-f"
    np.testing.assert_array_equal(instance.depot_xy, [[0, 0], [10, 0]])
    np.testing.assert_array_equal(instance.customer_xy, [[3, 4], [10, 5], [0, 7]])
    problem = routing_problem(instance)
    assert problem.start_costs[0, 0] == 5.0 and problem.return_costs is not None  # 3-4-5
    ceiled = routing_problem(read_dat(path, "Prodhon"))
    assert ceiled.target_costs[0, 1] == np.ceil(100 * np.hypot(7, 1))  # 707.1... -> 708


def test_tour_decoding(tmp_path: Path) -> None:
    """Nodes 1..m depots, then customers, then the depots' copies; the file's tour may start
    anywhere on the cycle."""
    path = tmp_path / "tiny.12.tour"
    path.write_text("NAME : tiny\nTYPE : TOUR\nTOUR_SECTION\n4\n6\n2\n5\n7\n1\n3\n-1\nEOF\n")
    # rotated to start at 1: 1 3 4 6 2 5 7 -> depot 1: customer 0, 1; depot 2: customer 2
    assert tour_routes(path, 2, 3) == [[0, 1], [2]]


@needs_data
@pytest.mark.parametrize("set_name", SETS)
def test_published_tours_measure_the_published_values(set_name: str) -> None:
    assert FOLDER is not None
    known, tours = best_known(FOLDER, set_name), tour_files(FOLDER, set_name)
    checked = 0
    for instance in instances(FOLDER, set_name):
        if instance.name not in known or instance.name not in tours:
            continue  # Or117-14-f: no best known value (and another convention); no tour
        path, _ = tours[instance.name]
        routes = tour_routes(path, len(instance.depot_xy), len(instance.customer_xy))
        length = float(route_lengths(routing_problem(instance), routes).sum())
        assert rounded_like_table(set_name, length) == known[instance.name], instance.name
        checked += 1
    expected = {"Barreto": 12, "Prodhon": 18, "Tuzun": 31}  # as published
    assert checked >= expected[set_name]

"""The MovingAI file readers: terrain letters, CRLF, and clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agent.planning.movingai import MapFormatError, load_scen, parse_map

MAP = "type octile\nheight 3\nwidth 4\nmap\n.@G.\nSTOW\n....\n"


def test_terrain_letters() -> None:
    expected = np.array([[0, 1, 0, 0], [0, 1, 1, 1], [0, 0, 0, 0]], dtype=bool)
    assert (parse_map(MAP) == expected).all()


def test_crlf_is_accepted() -> None:
    assert (parse_map(MAP.replace("\n", "\r\n")) == parse_map(MAP)).all()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("height 3\nwidth 4\n.@G.\n", "header"),
        (MAP.replace("height 3", "height x"), "integers"),
        (MAP.replace("....\n", ""), "3 rows announced"),
        (MAP.replace("STOW", "ST"), "line 6 has 2 of 4"),
        (MAP.replace("STOW", "ST?W"), "unknown terrain"),
    ],
)
def test_malformed_maps_say_where(text: str, needle: str) -> None:
    with pytest.raises(MapFormatError, match=needle):
        parse_map(text, "m.map")


def test_scen_rows_are_row_col(tmp_path: Path) -> None:
    scen = tmp_path / "m.map.scen"
    scen.write_text("version 1\n3\tm.map\t4\t3\t0\t2\t3\t0\t3.82842712\n")
    (query,) = load_scen(scen)
    assert (query.bucket, query.start, query.goal) == (3, (2, 0), (0, 3))
    assert query.optimal_length == pytest.approx(3.82842712)
    scen.write_text("version 1\nnot a line\n")
    with pytest.raises(MapFormatError, match="line 2"):
        load_scen(scen)

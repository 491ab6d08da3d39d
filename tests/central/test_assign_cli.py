"""`swarm assign` with a map: a blocked or off-map unit or target is refused, naming it; a
target that no unit can reach is said and left out, with no crash, whatever the method."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from central.assign_cli import main

ROOT = Path(__file__).resolve().parents[2]
CITY = str(ROOT / "sim" / "scenarios" / "city_blocks.toml")  # first block 1.2..3.2 m square
# A 10 x 10 cell MovingAI map (1 m cells) with a walled pocket: cell (col 8, row 8) is free but
# enclosed by the ring of walls at cols/rows 7 and 9, so no path reaches it (by construction).
POCKET_ROWS = ["." * 10] * 7 + [".......@@@", ".......@.@", ".......@@@"]


def _problem(tmp_path: Path, **fields: object) -> Path:
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(fields))
    return path


@pytest.mark.parametrize(
    ("units", "targets", "words"),
    [
        ([[0.6, 0.6], [10.2, 0.6]], [[2.0, 2.0], [9.0, 3.8]], "targets[0] = [2, 2] is off the map"),
        ([[0.6, 0.6]], [[9.0, 3.8], [50.0, 3.8], [3.8, 1.8]], "targets[1] = [50, 3.8]"),
        ([[0.6, 0.6], [2.2, 2.2]], [[9.0, 3.8]], "units[1] = [2.2, 2.2]"),
    ],
)
def test_blocked_or_off_map_points_are_refused(
    tmp_path: Path, units: list, targets: list, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _problem(tmp_path, units=units, targets=targets, map=CITY)
    assert main([str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarm assign: ") and words in err and "Traceback" not in err


@pytest.mark.parametrize("method", ["auto", "auction", "multi-auction"])
def test_an_unreachable_target_is_said_and_left_out(
    tmp_path: Path, method: str, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "pocket.map").write_text(
        "type octile\nheight 10\nwidth 10\nmap\n" + "\n".join(POCKET_ROWS) + "\n"
    )
    # one unit, three targets (routes under auto): the pocket's centre (8.5, 8.5) is target 1
    path = _problem(
        tmp_path,
        units=[[0.5, 0.5]],
        targets=[[4.5, 0.5], [8.5, 8.5], [0.5, 4.5]],
        map="pocket.map",
    )
    assert main([str(path), "--method", method]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)
    assert result["unreachable"] == [1] and 1 in result["unassigned"]
    assert all(1 not in route for route in result["routes"])
    assert "targets [1] cannot be reached from any unit" in err

"""`swarm bench avoidance`: the JSON rows, the table, the exit codes.

Oracles: closed-form bounds (no run can finish faster than its free flight, so the completion
ratio is >= 1 - one step; a deadlock-free run has a finite ratio), and the figures' definitions.
"""

from __future__ import annotations

import json

import pytest

from agent.avoidance import bench_cli
from central import cli

KEYS = {
    "method",
    "scenario",
    "n",
    "completion_ratio",
    "min_separation_m",
    "radius_m",
    "deadlocked",
    "step_us",
}


def _rows(capsys, argv: list[str]) -> tuple[int, list[dict]]:
    code = cli.main(argv)
    out = capsys.readouterr().out
    return code, [json.loads(line) for line in out.splitlines() if line.strip()]


def test_json_rows_for_drca_through_the_swarm_command(capsys) -> None:
    argv = ["bench", "avoidance", "--scenario", "circle", "--n", "4", "--method", "drca"]
    code, rows = _rows(capsys, [*argv, "--json"])
    assert code == 0 and len(rows) == 1
    row = rows[0]
    assert KEYS <= set(row)
    assert (row["method"], row["scenario"], row["n"]) == ("drca", "circle", 4)
    # 4 agents on a circle of radius 0.09 (200 / 1.5) sqrt(4 / 250) = 1.518 m: 3.036 m at
    # 0.35 m/s. Never faster than free flight, but the last step may land up to one dt
    # (0.05 s) early on the 0.01 m arrival circle.
    assert row["completion_ratio"] >= 1.0 - 0.05 / (3.036 / 0.35)
    assert row["min_separation_m"] >= 0.0 and row["deadlocked"] is False
    assert row["radius_m"] == 0.09 and row["step_us"] > 0


def test_orca_row_when_the_peer_is_installed(capsys) -> None:
    pytest.importorskip("pyrvo")
    argv = ["avoidance", "--scenario", "crossing", "--n", "6", "--seed", "1", "--method", "orca"]
    assert bench_cli.main([*argv, "--json"]) in (0, 1)
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert rows[0]["method"] == "orca" and rows[0]["n"] == 6


def test_table_without_json(capsys) -> None:
    code = bench_cli.main(["avoidance", "--n", "3", "--method", "drca"])
    lines = capsys.readouterr().out.splitlines()
    assert code == 0
    assert lines[0].split()[:3] == ["method", "scenario", "n"]
    assert lines[1].split()[:3] == ["drca", "circle", "3"]


@pytest.mark.parametrize(
    "argv", [["planners"], ["avoidance", "--n", "1"], ["avoidance", "--scenario", "ring"]]
)
def test_usage_errors_exit_2(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as raised:
        bench_cli.main(argv)
    assert raised.value.code == 2

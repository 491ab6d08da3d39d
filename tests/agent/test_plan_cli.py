"""`swarm plan` on a map and scenario file made here, checked against Dijkstra."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.oracles import dijkstra_lengths

ROOT = Path(__file__).resolve().parents[2]


def _write_benchmark(folder: Path, wrong_last: bool) -> Path:
    rng = np.random.default_rng(5)
    blocked = rng.random((30, 40)) < 0.25
    blocked[0, 0] = False
    rows = ["".join("@" if b else "." for b in row) for row in blocked]
    map_path = folder / "made.map"
    map_path.write_text("type octile\r\nheight 30\r\nwidth 40\r\nmap\r\n" + "\r\n".join(rows))
    lengths = dijkstra_lengths(blocked, (0, 0))
    goals = [tuple(int(v) for v in cell) for cell in np.argwhere(np.isfinite(lengths))[-12:]]
    lines = ["version 1"]
    for i, (row, col) in enumerate(goals):
        optimal = lengths[row, col] + (1.0 if wrong_last and i == len(goals) - 1 else 0.0)
        lines.append(f"{i % 3}\tmade.map\t40\t30\t0\t0\t{col}\t{row}\t{optimal:.8f}")
    (folder / "made.map.scen").write_text("\n".join(lines) + "\n")
    return map_path


def _plan(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "central.cli", "plan", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_json_lines_and_summary(tmp_path: Path) -> None:
    map_path = _write_benchmark(tmp_path, wrong_last=False)
    result = _plan("--map", str(map_path), "--json")
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    queries, summary = lines[:-1], lines[-1]["summary"]
    assert len(queries) == 12 and summary["queries"] == 12 and summary["optimal"] == 12
    for query in queries:
        assert {"bucket", "start", "goal", "optimal", "length", "time_s", "expanded"} <= set(query)
        assert query["optimal"] and abs(query["length"] - query["optimal_length"]) < 1e-6


def test_bucket_limit_and_reference_planner(tmp_path: Path) -> None:
    map_path = _write_benchmark(tmp_path, wrong_last=False)
    result = _plan(
        "--map", str(map_path), "--json", "--bucket", "1", "--limit", "2", "--planner", "astar"
    )
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [q["bucket"] for q in lines[:-1]] == [1, 1]
    assert lines[-1]["summary"]["planner"] == "astar"


def test_a_wrong_length_fails_and_the_table_says_so(tmp_path: Path) -> None:
    map_path = _write_benchmark(tmp_path, wrong_last=True)
    result = _plan("--map", str(map_path))
    assert result.returncode == 1
    assert "11/12 optimal" in result.stdout


def test_a_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    result = _plan("--map", str(tmp_path / "absent.map"))
    assert result.returncode == 2 and "absent.map" in result.stderr


def test_a_bucket_the_file_lacks_is_refused(tmp_path: Path) -> None:
    map_path = _write_benchmark(tmp_path, wrong_last=False)  # buckets 0, 1, 2
    result = _plan("--map", str(map_path), "--bucket", "999")
    assert result.returncode == 2
    assert "no bucket [999] in the .scen file (its buckets: 0..2)" in result.stderr
    assert _plan("--map", str(map_path), "--bucket", "-1", "--json").returncode == 0

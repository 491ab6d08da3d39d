"""`swarm record`'s own checks, before it connects anywhere: exit 2 and one line naming the
problem (bad input never gets a traceback)."""

from __future__ import annotations

from pathlib import Path

import pytest

from central.record import main

UNREACHABLE = ["--connect", "tcp/127.0.0.1:1", "--connect-timeout-s", "0.5"]


@pytest.mark.parametrize(
    ("args", "said"),
    [
        ([], "nothing to do"),
        (["--out", "/nonexistent-folder/run.mcap"], "no folder /nonexistent-folder for --out"),
        (["--out", "run.mcap", "--scenario", "no-such.toml"], "no scenario file no-such.toml"),
    ],
)
def test_bad_options_exit_2_with_one_line(
    args: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([*args, *UNREACHABLE]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0]


def test_an_existing_file_is_not_overwritten(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    taken = tmp_path / "run.mcap"
    taken.write_bytes(b"an earlier recording")
    assert main(["--out", str(taken), *UNREACHABLE]) == 2
    assert "exists" in capsys.readouterr().err
    assert taken.read_bytes() == b"an earlier recording"

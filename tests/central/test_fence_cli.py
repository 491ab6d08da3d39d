"""`swarm fence`'s own checks, before it connects: a bad polygon or a bad vertex exits 2 with
one line that says why; a file's [geofence] table is read as a scenario's."""

from __future__ import annotations

from pathlib import Path

import pytest

from central.fence_cli import build_parser, fence_of, main


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["set", "--keep-out", "1,1", "2,2", "2,1", "1,2"], "keep-out 0: edges 0 and 2 cross"),
        (["set", "--keep-out", "1,1", "2,1"], "keep-out 0: a polygon needs at least 3"),
        (["set", "--keep-out", "1,1", "2", "3,3"], "'2' is not a vertex X,Y"),
        (["set", "--keep-in", "0,0", "nan,1", "1,1"], "a vertex must be finite"),
        (["set"], "set needs a --keep-out"),
        (["clear", "--keep-out", "1,1", "2,1", "2,2"], "clear takes no zones"),
    ],
)
def test_bad_fences_exit_2_with_the_reason(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert words in capsys.readouterr().err


def test_a_file_gives_zones_with_height_bands(tmp_path: Path) -> None:
    path = tmp_path / "fence.toml"
    path.write_text(
        "[geofence]\nkeep_in_m = [[0, 0], [9, 0], [9, 9], [0, 9]]\n"
        "[[geofence.keep_out]]\npolygon_m = [[1, 1], [2, 1], [2, 2]]\n"
        "z_min_m = 1.0\nz_max_m = 3.0\n"
    )
    fence = fence_of(build_parser().parse_args(["set", "--file", str(path)]))
    assert len(fence.keep_in_m) == 4 and fence.keep_out[0].z_max_m == 3.0
    assert fence.keep_out_at(1.8, 1.2, 2.0) == 0 and fence.keep_out_at(1.8, 1.2, 0.5) is None

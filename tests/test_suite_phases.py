"""The realtime phase of `make test` (tests/conftest.py) names files that exist, and marks
their tests: a renamed file would silently move its wall-clock tests onto two workers."""

from __future__ import annotations

import pytest

from tests.conftest import LONGEST_FIRST, REALTIME_FILES, SOLO_FILES, TESTS


def test_every_realtime_file_exists() -> None:
    missing = sorted(f for f in REALTIME_FILES if not (TESTS / f).is_file())
    assert missing == [], f"REALTIME_FILES names files that are gone: {missing}"


def test_every_longest_first_file_exists() -> None:
    missing = sorted(f for f in LONGEST_FIRST if not (TESTS / f).is_file())
    assert missing == [], f"LONGEST_FIRST names files that are gone: {missing}"


def test_realtime_files_are_marked(request: pytest.FixtureRequest) -> None:
    items = request.session.items
    marked = {
        str(item.path.relative_to(TESTS).as_posix())
        for item in items
        if item.get_closest_marker("realtime") is not None
    }
    collected = {str(item.path.relative_to(TESTS).as_posix()) for item in items}
    assert marked == REALTIME_FILES & collected


def test_the_solo_files_are_realtime_and_the_makefile_runs_them_alone() -> None:
    """The Makefile's last two phases name exactly the real-time and the solo files (they run
    them by path, without collecting the whole suite again)."""
    assert SOLO_FILES <= REALTIME_FILES
    makefile = (TESTS.parent / "Makefile").read_text().replace("\\\n", " ")
    named = {}
    for name in ("SOLO", "REALTIME"):
        (line,) = [x for x in makefile.splitlines() if x.startswith(f"{name} :=")]
        named[name] = {p.removeprefix("tests/") for p in line.split(":=", 1)[1].split()}
    assert named["SOLO"] == set(SOLO_FILES)
    assert named["REALTIME"] == set(REALTIME_FILES - SOLO_FILES)

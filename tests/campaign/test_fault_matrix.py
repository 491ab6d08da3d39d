"""Every fault kind of tests/faults/test_faults.py across real processes (lockstep), one run
each: detected with the right code and level within its bound, the target reassigned when the
vehicle cannot go on, every target reached once, healthy vehicles silent. `make test` runs
four of them (test_faults.py SHORT_KINDS). Prints one line per kind and the tally."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.faults.test_faults import CASES, check_fault_run

pytestmark = [pytest.mark.campaign, pytest.mark.timeout(3600)]


def test_every_fault_kind_across_processes(tmp_path: Path) -> None:
    failed: list[str] = []
    for kind in CASES:
        (tmp_path / kind).mkdir()
        try:
            check_fault_run(kind, tmp_path / kind)
            print(f"fault {kind}: passed")
        except AssertionError as error:  # one kind that goes wrong: counted, the others run
            failed.append(kind)
            print(f"fault {kind}: FAILED {str(error)[:400]}")
    print(f"fault matrix: {len(CASES)} kinds, {len(CASES) - len(failed)} passed, failed {failed}")
    assert failed == []

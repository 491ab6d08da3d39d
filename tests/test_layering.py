"""The house rule that keeps algorithms testable: pure cores and nodes never touch transport.

Checked two ways: no import statement names zenoh or pymavlink in those modules, and importing
them in a fresh interpreter where zenoh and pymavlink cannot be imported at all still works
(so no indirect import sneaks in either).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PURE_PACKAGES = [
    "agent/planning",
    "agent/avoidance",
    "agent/guidance",
    "agent/control",
    "agent/estimation",
    "agent/pipeline",
    "central/assignment",
    "sim/vehicles",
    "sim/targets",
    "central/tracking",
    "central/surveillance",
]
PURE_MODULES = ["agent/mission.py", "agent/bidding.py", "agent/reports.py"]
NODE_MODULES = [
    "agent/node.py",
    "agent/autopilot_node.py",
    "central/node.py",
    "central/rounds.py",
    "central/decide.py",
    "central/commands.py",
    "central/health_policy.py",
    "central/follow_policy.py",
    "sim/node.py",
    "sim/monitor.py",
    "central/watch_view.py",  # swarm watch's renderer and what it keeps: no transport
    "central/watch_frame.py",
    "central/watch_state.py",
]
TRANSPORT = {"zenoh", "pymavlink"}
PURE_ALLOWED = {"numpy", "scipy", "filterpy", "numba", "__future__"}


def _pure() -> list[Path]:
    files = [f for package in PURE_PACKAGES for f in sorted((ROOT / package).glob("*.py"))]
    return files + [ROOT / m for m in PURE_MODULES]


def _modules() -> list[Path]:
    return _pure() + [ROOT / m for m in NODE_MODULES]


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_the_pure_packages_exist() -> None:
    for package in PURE_PACKAGES:
        assert list((ROOT / package).glob("*.py")), f"{package} has no modules"
    for module in PURE_MODULES:
        assert (ROOT / module).is_file(), f"{module} is missing"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_transport_import(path: Path) -> None:
    assert not (_imports(path) & TRANSPORT)


@pytest.mark.parametrize("path", _pure(), ids=lambda p: str(p.relative_to(ROOT)))
def test_pure_cores_import_only_maths(path: Path) -> None:
    stdlib = set(sys.stdlib_module_names)
    own = {"agent", "central", "sim", "messages"}
    extra = _imports(path) - stdlib - PURE_ALLOWED - own
    assert not extra, f"{path.name} imports {extra}"
    assert not ({"time", "random", "logging", "threading"} & _imports(path))


def test_cores_and_nodes_import_without_zenoh() -> None:
    modules = [str(p.relative_to(ROOT).with_suffix("")).replace("/", ".") for p in _modules()]
    code = "import sys\nsys.modules['zenoh'] = None\nsys.modules['pymavlink'] = None\n" + "".join(
        f"import {m}\n" for m in modules
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr

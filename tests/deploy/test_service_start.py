"""The installed agent starts as its unit says: install.sh into a temporary prefix, then the
unit's own ExecStart= line, run with the unit's Environment= only (no PYTHONPATH, cwd /),
reaches a real router on 127.0.0.1 and announces itself; SIGTERM takes it (and its
liveliness token) down cleanly. systemd itself cannot run in this container, so the service
manager's part (user, sandbox) is what `systemd-analyze verify` covers in test_install.py.

With --warm-cache the install compiles the planners into the prefix's numba cache, so the
service starts warm: the cache's files are the same (names, sizes, mtimes) after the agent has
run. Slow: that install compiles every planner (several seconds on a loaded machine).
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from messages.keys import Keys
from messages.transport import client_config
from tests.agent.test_check import free_port, router  # noqa: F401 - the router fixture

pytestmark = [pytest.mark.integration, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]
FLEET = "servicetest"


def unit_command(unit: Path) -> tuple[list[str], dict[str, str]]:
    """(ExecStart argv, Environment= variables) of a unit file."""
    argv: list[str] = []
    env: dict[str, str] = {}
    for line in unit.read_text().splitlines():
        if line.startswith("ExecStart="):
            argv = shlex.split(line.removeprefix("ExecStart="))
        elif line.startswith("Environment="):
            name, _, value = line.removeprefix("Environment=").partition("=")
            env[name] = value
    return argv, env


def cache_files(cache: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in cache.rglob("*.nb*")}


def token_up(session: zenoh.Session, key: str) -> bool:
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))


def test_installed_agent_starts_from_its_unit(tmp_path: Path, router: int) -> None:  # noqa: F811
    prefix = tmp_path / "root"
    subprocess.run(
        ["sh", str(ROOT / "deploy/install.sh"), "--prefix", str(prefix), "--no-user"]
        + ["--python", sys.executable, "--reuse-site-packages", "--id", "2", "--fleet", FLEET]
        + ["--link", "sim://", "--scenario", str(ROOT / "sim/scenarios/city_blocks.toml")]
        + ["--warm-cache"],
        check=True,
        capture_output=True,
        timeout=120,
    )
    config = prefix / "etc/zenswarm/agent.toml"  # a local edit: this test's router port
    config.write_text(config.read_text().replace(":7447", f":{router}"))
    argv, unit_env = unit_command(prefix / "etc/systemd/system/zenswarm-agent.service")
    assert argv[0] == str(prefix / "opt/zenswarm/venv/bin/swarm")
    env = {"PATH": os.environ["PATH"], **unit_env}
    cache = Path(unit_env["NUMBA_CACHE_DIR"])
    assert cache.is_relative_to(prefix)
    warmed = cache_files(cache)
    # install.sh --warm-cache (swarm warm --only ground flight) filled it with both planners
    # and their map edits: the ground robot's JPS+ and its incremental repair, the
    # quadrotor's voxel search and its edit of the legal moves
    indexed = {Path(name).name.split("-")[0] for name in warmed if name.endswith(".nbi")}
    wanted = {"jps._search", "incremental._reopen", "astar3d._search", "astar3d._allowed_moves_at"}
    assert wanted <= indexed, sorted(indexed)
    log = (tmp_path / "agent.log").open("wb")
    agent = subprocess.Popen(
        argv, cwd="/", env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    key = Keys(FLEET).alive("agent", 2)
    try:
        with zenoh.open(client_config([f"tcp/127.0.0.1:{router}"])) as session:
            deadline = time.monotonic() + 120  # a cold numba cache: every planner compiles
            while not token_up(session, key):
                assert agent.poll() is None, (tmp_path / "agent.log").read_text()
                assert time.monotonic() < deadline, "the agent did not come up in 120 s"
                time.sleep(0.2)
            agent.send_signal(signal.SIGTERM)
            assert agent.wait(timeout=20) == 0
            assert not token_up(session, key)
    finally:
        if agent.poll() is None:
            os.killpg(agent.pid, signal.SIGKILL)
            agent.wait()
        log.close()
    assert cache_files(cache) == warmed  # loaded from the cache, nothing compiled again

"""The agent process defers scipy.stats (messages.lazy_imports): it is not imported by the agent's
start-up, and filterpy's statistics still give scipy's answers when they are used.

Each case runs in a fresh interpreter (the deferral only applies before filterpy is imported).
Oracle: scipy.stats.multivariate_normal.logpdf, and filterpy's own numbers computed in an
interpreter without the deferral.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "sim" / "scenarios" / "city_blocks.toml"

START_UP = f"""
import sys
from messages.lazy_imports import defer_filterpy_stats
assert defer_filterpy_stats()
from agent.config import agent_config
from agent.node import AgentNode
from messages.keys import Keys
from messages.scenario import load_scenario
scenario, text = load_scenario({str(SCENARIO)!r})
AgentNode(scenario.vehicles[0].id, scenario, agent_config(scenario, text), Keys("t"))
print("scipy.stats" in sys.modules)
"""

# an EKF update and its log-likelihood, the filterpy.stats names used directly afterwards
FILTER = """
import json, sys
import numpy as np
if sys.argv[1] == "defer":
    from messages.lazy_imports import defer_filterpy_stats
    assert defer_filterpy_stats()
from filterpy.kalman import ExtendedKalmanFilter
f = ExtendedKalmanFilter(dim_x=2, dim_z=1)
f.x = np.array([1.0, 0.5]); f.P = np.diag([0.4, 0.2]); f.R = np.array([[0.1]])
f.update(np.array([1.3]), HJacobian=lambda x: np.array([[1.0, 0.0]]), Hx=lambda x: x[:1])
import filterpy.stats
out = {"x": f.x.tolist(), "log_likelihood": float(f.log_likelihood),
       "gaussian": float(filterpy.stats.gaussian(1.0, 0.0, 2.0)),
       "logpdf": float(filterpy.stats.logpdf([0.3, -0.2], [0.0, 0.0], [[1.0, 0.2], [0.2, 0.5]]))}
print(json.dumps(out))
"""


def run(code: str, *args: str) -> str:
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout.strip()


def test_agent_start_up_does_not_import_scipy_stats() -> None:
    assert run(START_UP) == "False"


def test_filterpy_statistics_unchanged_when_used() -> None:
    from scipy.stats import multivariate_normal

    deferred, plain = json.loads(run(FILTER, "defer")), json.loads(run(FILTER, "plain"))
    assert deferred == plain  # same library code, only imported later: bit-identical
    oracle = multivariate_normal([0.0, 0.0], [[1.0, 0.2], [0.2, 0.5]]).logpdf([0.3, -0.2])
    assert abs(deferred["logpdf"] - oracle) < 1e-12
    # the innovation 1.3 - 1.0 = 0.3 with S = P00 + R = 0.5: log N(0.3; 0, 0.5)
    assert abs(deferred["log_likelihood"] - multivariate_normal(0.0, 0.5).logpdf(0.3)) < 1e-12

"""Start-up footprint of the agent and central processes: filterpy's statistics loaded only
when used.

`import filterpy.kalman` imports `filterpy.stats`, which imports `scipy.stats` at its top
(about 40 MB of RSS and 0.6-0.8 s of start-up on a companion computer: tests/bench/
bench_footprint.py), for a single function the filters use: `logpdf`, called only when a
filter's `likelihood`/`log_likelihood` is read -- which zenswarm never does (it computes its
own NIS). defer_filterpy_stats() registers a stand-in `filterpy.stats` package before filterpy
is imported: its `logpdf` imports the real module on first call, and any other name is looked
up in the real module on first access (PEP 562 module `__getattr__`), so behaviour is the same,
only later. Called by the agent process before it imports the node, and by central's entry
point (`python -m central`, what `swarm up` starts) before it imports its modules: its tracker
is a filterpy filter too. Tests and other processes import filterpy as usual.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

REAL = "filterpy.stats.stats"


def _real() -> types.ModuleType:
    return importlib.import_module(REAL)


def logpdf(*args: Any, **kwargs: Any) -> Any:
    """filterpy.stats.logpdf, imported on first call."""
    return _real().logpdf(*args, **kwargs)


def _getattr(name: str) -> Any:
    if name.startswith("__"):
        raise AttributeError(name)
    return getattr(_real(), name)


def defer_filterpy_stats() -> bool:
    """Install the stand-in unless filterpy.stats is already imported (or filterpy absent);
    True when installed."""
    if "filterpy.stats" in sys.modules:
        return False
    spec = importlib.util.find_spec("filterpy")
    if spec is None or not spec.submodule_search_locations:
        return False
    stand_in = types.ModuleType("filterpy.stats", __doc__)
    stand_in.__path__ = [str(Path(next(iter(spec.submodule_search_locations))) / "stats")]
    stand_in.__package__ = "filterpy.stats"
    stand_in.logpdf = logpdf  # type: ignore[attr-defined]
    stand_in.__getattr__ = _getattr  # type: ignore[method-assign]
    sys.modules["filterpy.stats"] = stand_in
    return True

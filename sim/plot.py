"""`swarm plot RUN`: planned vs true vs estimated paths per vehicle, and the deviation from
the plan over time (in the spirit of the paper's Fig. 6), as a PNG."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def deviation_from_paths(
    true_txy: np.ndarray, paths: list[tuple[float, list[tuple[float, float]]]]
) -> np.ndarray:
    """Distance (m) from each true position to the path being followed at that time."""
    out = np.full(len(true_txy), np.nan)
    if not paths:
        return out
    starts = [t for t, _ in paths]
    for i, (t, x, y) in enumerate(true_txy):
        k = int(np.searchsorted(starts, t, side="right")) - 1
        if k < 0:
            continue
        points = np.asarray(paths[k][1], dtype=float)
        if len(points) < 2:
            out[i] = float(np.hypot(x - points[0, 0], y - points[0, 1]))
            continue
        a, b = points[:-1], points[1:]
        ab = b - a
        lengths = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
        u = np.clip(np.einsum("ij,ij->i", np.array([x, y]) - a, ab) / lengths, 0.0, 1.0)
        out[i] = float(np.min(np.hypot(*(np.array([x, y]) - (a + u[:, None] * ab)).T)))
    return out


def plot_trace(trace: dict[str, Any], out: Path) -> dict[int, float]:
    """Write the figure; returns each vehicle's maximum deviation from its plan (m)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    flying = [(vid, d["altitude"]) for vid, d in trace["vehicles"].items() if "altitude" in d]
    if flying:  # quadrotors: a third panel, their true altitude over time
        fig, (world, deviation, altitude) = plt.subplots(1, 3, figsize=(20, 6))
        _plot_altitudes(altitude, flying, trace.get("obstacle_heights", []))
    else:
        fig, (world, deviation) = plt.subplots(1, 2, figsize=(14, 6))
    for (xmin, ymin, *_), top in zip(
        trace["obstacles"], trace.get("obstacle_heights", []), strict=False
    ):
        if top is not None:
            world.annotate(f"{top:g} m", (xmin, ymin), textcoords="offset points", xytext=(3, 3))
    for xmin, ymin, xmax, ymax, known in trace["obstacles"]:
        world.add_patch(
            Rectangle(
                (xmin, ymin),
                xmax - xmin,
                ymax - ymin,
                color="0.6" if known else "0.85",
                hatch=None if known else "//",
            )
        )
    worst: dict[int, float] = {}
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    vehicles = sorted(trace["vehicles"].items(), key=lambda kv: int(kv[0]))
    for index, (vid, data) in enumerate(vehicles):
        colour = colours[index % len(colours)]
        true = np.asarray(data["true"], dtype=float).reshape(-1, 3)
        estimated = np.asarray(data["estimated"], dtype=float).reshape(-1, 3)
        for n, (_, points) in enumerate(data["paths"]):
            p = np.asarray(points)
            world.plot(
                p[:, 0],
                p[:, 1],
                "--",
                color=colour,
                lw=1,
                label=f"{vid} planned" if n == 0 else None,
            )
        if len(true):
            world.plot(true[:, 1], true[:, 2], "-", color=colour, lw=1.5, label=f"{vid} true")
        if len(estimated):
            world.plot(
                estimated[:, 1],
                estimated[:, 2],
                ":",
                color=colour,
                lw=1.5,
                label=f"{vid} estimated",
            )
        dev = deviation_from_paths(true, [(t, p) for t, p in data["paths"]])
        if np.isfinite(dev).any():
            deviation.plot(true[:, 0], dev * 100, color=colour, label=f"vehicle {vid}")
            worst[int(vid)] = float(np.nanmax(dev))
    for name, (x, y) in trace["targets"].items():
        world.plot(x, y, "r*", ms=10)
        world.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4))
    width, height = trace["map"]
    world.set(
        xlim=(0, width),
        ylim=(0, height),
        aspect="equal",
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"{trace['scenario']}: planned (--), true (-), estimated (:)",
    )
    world.legend(fontsize=7, loc="upper right", ncol=2)
    deviation.set(
        xlabel="sim time (s)",
        ylabel="true deviation from the plan (cm)",
        title="deviation from the planned path",
    )
    deviation.grid(True, alpha=0.3)
    deviation.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return worst


def _plot_altitudes(axes: Any, flying: list[tuple[str, Any]], heights: list[Any]) -> None:
    """True altitude (m) over sim time per quadrotor, with the buildings' heights dotted."""
    for vid, samples in sorted(flying, key=lambda kv: int(kv[0])):
        z = np.asarray(samples, dtype=float).reshape(-1, 2)
        axes.plot(z[:, 0], z[:, 1], label=f"vehicle {vid}")
    for top in sorted({h for h in heights if h is not None}):
        axes.axhline(top, color="0.6", ls=":", lw=1)
    axes.set(xlabel="sim time (s)", ylabel="true altitude (m)", title="altitude (buildings :)")
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=8)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="swarm plot",
        description="Draw a `swarm up` run: planned, true and estimated paths per vehicle, "
        "and the true deviation from the plan over time (PNG).",
    )
    parser.add_argument(
        "run",
        type=Path,
        nargs="?",
        default=Path("runs") / "latest",
        help="a run folder (default runs/latest)",
    )
    parser.add_argument("--out", type=Path, help="PNG file (default RUN/plot.png)")
    args = parser.parse_args(argv)
    try:
        trace = json.loads((args.run / "trace.json").read_text())
    except (OSError, ValueError) as err:
        print(f"swarm plot: cannot read {args.run}/trace.json: {err}", file=sys.stderr)
        return 2
    out = args.out or args.run / "plot.png"
    worst = plot_trace(trace, out)
    for vid, value in sorted(worst.items()):
        print(f"vehicle {vid}: max deviation from its plan {value * 100:.1f} cm")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""`swarm plot RUN`: planned vs true vs estimated paths per vehicle, and the deviation from
the plan over time (in the spirit of the paper's Fig. 6), as a PNG. With surveillance and free
agents (issue 12) it also shades each unit's zone (its newest Patrol or keep-in, in its
colour), draws every free agent's true track (black, dotted, its id at the start) and
thickens a vehicle's true path where it followed one."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from messages.zone import zone_cells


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


def zone_masks(trace: dict[str, Any]) -> dict[int, np.ndarray]:
    """Each unit's zone in the trace, bool (rows, cols) on the map's grid (row 0 at y = 0)."""
    masks = {}
    for vid, zone in trace.get("zones", {}).items():
        cells = zone_cells(zone["runs"], zone["rows"] * zone["cols"])
        masks[int(vid)] = np.array(cells, dtype=bool).reshape(zone["rows"], zone["cols"])
    return masks


def plot_trace(trace: dict[str, Any], out: Path) -> dict[int, float]:
    """Write the figure; returns each vehicle's maximum deviation from its plan (m)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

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
    fence = trace.get("geofence", {})  # the scenario's (messages/fence.py)
    if fence.get("keep_in_m"):
        world.add_patch(Polygon(fence["keep_in_m"], fill=False, ec="green", ls="--", lw=1.5))
    for zone in fence.get("keep_out", []):
        world.add_patch(Polygon(zone["polygon_m"], color="red", alpha=0.25, hatch="xx"))
    worst: dict[int, float] = {}
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    vehicles = sorted(trace["vehicles"].items(), key=lambda kv: int(kv[0]))
    colour_of = {int(vid): colours[i % len(colours)] for i, (vid, _) in enumerate(vehicles)}
    _plot_zones(world, trace, colour_of)
    _plot_free_agents(world, trace, colour_of)
    for vid, data in vehicles:
        colour = colour_of[int(vid)]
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
        for start_s, end_s, _target in trace.get("following", {}).get(vid, []):
            dev[(true[:, 0] >= start_s) & (true[:, 0] <= end_s)] = np.nan  # no plan to follow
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


def _plot_zones(world: Any, trace: dict[str, Any], colour_of: dict[int, str]) -> None:
    """Each unit's zone shaded in its colour."""
    from matplotlib.colors import to_rgba

    for vid, mask in zone_masks(trace).items():
        cell_m = trace["zones"][str(vid)]["cell_m"]
        rgba = np.zeros((*mask.shape, 4))
        rgba[mask] = to_rgba(colour_of.get(vid, "0.5"), alpha=0.18)
        rows, cols = mask.shape
        world.imshow(rgba, origin="lower", extent=(0, cols * cell_m, 0, rows * cell_m), zorder=0)


def _plot_free_agents(world: Any, trace: dict[str, Any], colour_of: dict[int, str]) -> None:
    """Free agents' true tracks; a vehicle's true path thick where it followed one."""
    for name, samples in trace.get("free_agents", {}).items():
        track = np.asarray(samples, dtype=float).reshape(-1, 3)
        if len(track):
            world.plot(track[:, 1], track[:, 2], "k:", lw=1.2)
            world.plot(track[0, 1], track[0, 2], "kx", ms=7)
            world.annotate(
                name, (track[0, 1], track[0, 2]), textcoords="offset points", xytext=(4, -10)
            )
    for vid, stretches in trace.get("following", {}).items():
        true = np.asarray(trace["vehicles"][vid]["true"], dtype=float).reshape(-1, 3)
        for start_s, end_s, _target in stretches:
            part = true[(true[:, 0] >= start_s) & (true[:, 0] <= end_s)]
            world.plot(part[:, 1], part[:, 2], "-", color=colour_of[int(vid)], lw=4, alpha=0.4)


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


# what `swarm up`'s monitor is fed (sim/launcher.py), by topic row: the same trace from a record
MONITORED = (
    "sim/truth",
    "vehicle/{vid}/state",
    "vehicle/{vid}/path",
    "vehicle/{vid}/health",
    "vehicle/{vid}/command",
    "central/assignment",
)


def trace_of_recording(path: Path) -> dict[str, Any]:
    """The trace of a recorded run (an MCAP file of `swarm record`): its messages fed, in the
    order recorded, to the monitor that `swarm up` feeds live (sim/monitor.py)."""
    from messages.record_file import Recording
    from messages.scenario import load_scenario_text
    from sim.monitor import RunMonitor

    recording = Recording(path)
    monitor = RunMonitor(load_scenario_text(recording.scenario_text, f"{path} (sim/scenario)"))
    for item in recording.messages():
        if item.topic.template in MONITORED:
            monitor.feed(item.message)
    return monitor.trace()


def read_trace(run: Path) -> dict[str, Any]:
    """A run folder's trace.json, or the trace of an MCAP recording."""
    if run.suffix == ".mcap":
        return trace_of_recording(run)
    trace: dict[str, Any] = json.loads((run / "trace.json").read_text())
    return trace


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="swarm plot",
        description="Draw a `swarm up` run: planned, true and estimated paths per vehicle, "
        "and the true deviation from the plan over time (PNG); with surveillance, each "
        "unit's zone, the free agents' tracks and who followed them.",
    )
    parser.add_argument(
        "run",
        type=Path,
        nargs="?",
        default=Path("runs") / "latest",
        help="a run folder, or an MCAP recording of one (swarm record; default runs/latest)",
    )
    parser.add_argument("--out", type=Path, help="PNG file (default RUN/plot.png)")
    args = parser.parse_args(argv)
    from messages.record_file import RecordError
    from messages.scenario import ScenarioError

    try:
        trace = read_trace(args.run)
    except (OSError, ValueError, RecordError, ScenarioError) as err:
        what = args.run if args.run.suffix == ".mcap" else args.run / "trace.json"
        print(f"swarm plot: cannot read {what}: {err}", file=sys.stderr)
        return 2
    default_out = args.run.with_suffix(".png") if args.run.suffix == ".mcap" else None
    out = args.out or default_out or args.run / "plot.png"
    worst = plot_trace(trace, out)
    for vid, value in sorted(worst.items()):
        print(f"vehicle {vid}: max deviation from its plan {value * 100:.1f} cm")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: what one frame of `swarm watch` costs (central/watch_view.py, watch_frame.py).

Run: `python tests/bench/bench_watch.py [--cols C] [--rows R] [--frames N]`.

What is measured: the surveillance map (10.8 x 7.6 m, its six boxes), four units each with a
quarter of it as its zone on the 0.1 m grid (108 x 76 cells), four vehicles and a 60-point
path, drawn N times on C x R characters (draw: the grid of cells), then N times as the whole
frame printed by rich to a string in colour (what the live view pays at each redraw). At the
default 4 Hz, a frame of F ms takes 4 F / 1000 of a core. Nothing here asserts; the figures
are printed.
"""

from __future__ import annotations

import argparse
import io
import time

from rich.console import Console

from central.watch_frame import FrameInfo, frame
from central.watch_view import BoxView, Snapshot, VehicleView, ZoneView, draw

RATE_HZ = 4.0  # swarm watch's default redraw rate


def surveillance_snapshot() -> Snapshot:
    zones = tuple(
        ZoneView(k + 1, 76, 108, 0.1, tuple(c // 27 == k for _ in range(76) for c in range(108)))
        for k in range(4)
    )
    boxes = tuple(
        BoxView(1 + 3 * i, 1 + 3 * j, 2.5 + 3 * i, 2.5 + 3 * j) for i in range(3) for j in range(2)
    )
    return Snapshot(
        width_m=10.8,
        height_m=7.6,
        boxes=boxes,
        vehicles=tuple(VehicleView(k, 1.0 + k, 1.0, 0.3 * k) for k in range(1, 5)),
        zones=zones,
        paths={1: tuple((0.1 * i, 0.5 + 0.05 * i) for i in range(60))},
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cols", type=int, default=200)
    parser.add_argument("--rows", type=int, default=50)
    parser.add_argument("--frames", type=int, default=50)
    args = parser.parse_args()
    snapshot = surveillance_snapshot()
    started = time.perf_counter()
    for _ in range(args.frames):
        draw(snapshot, args.cols - 2, args.rows)
    draw_ms = (time.perf_counter() - started) / args.frames * 1e3
    console = Console(file=io.StringIO(), width=args.cols, force_terminal=True)
    started = time.perf_counter()
    for _ in range(args.frames):
        console.print(frame(snapshot, FrameInfo(sim_time_s=1.0, coordination="closest"),
                            args.cols, args.rows))  # fmt: skip
    frame_ms = (time.perf_counter() - started) / args.frames * 1e3
    print(
        f"swarm watch, {args.cols} x {args.rows} characters, 4 zones: draw {draw_ms:.1f} ms, "
        f"whole frame printed {frame_ms:.1f} ms ({frame_ms * RATE_HZ / 10:.0f} % of a core "
        f"at {RATE_HZ:g} Hz)"
    )


if __name__ == "__main__":
    main()

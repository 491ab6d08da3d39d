"""One frame of `swarm watch` as rich renderables: the map in a border, its legend, the
vehicles' table, the targets and central's warnings. Pure: no transport, no clock.

The map's cells are those of central/watch_view.py; the border adds one character on each
side, so the map's cell (row, col) is the frame's line 1 + row (after the header line and
the top border: see MAP_FIRST_LINE), character 1 + col.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rich.console import Group, RenderableType
from rich.text import Text

from central.watch_view import (
    ARROWS,
    BOX,
    FREE_AGENT,
    LOST,
    PATH,
    TARGET_MARKS,
    TARGET_STYLES,
    UNKNOWN_BOX,
    Grid,
    Snapshot,
    draw,
    vehicle_symbol,
)

MAP_FIRST_LINE = 2  # the header line, then the top border
WARNING_LINES = 3  # the newest warnings of central a frame shows
BORDER_STYLE = "grey50"


@dataclass(frozen=True)
class FrameInfo:
    """What a frame says besides the map: the sim time (s), central's coordination, and
    notes (central's warnings, a silent sim or central), newest last."""

    sim_time_s: float = math.nan
    coordination: str = ""
    notes: tuple[str, ...] = ()


def lines_besides_map(vehicles: int) -> int:
    """How many lines a frame takes besides the map's rows: header, two borders, legend (2),
    the vehicles' table (its head, a row each), targets (2: it wraps), free agents, notes,
    and one for the cursor."""
    return 1 + 2 + 2 + (1 + vehicles) + 2 + 1 + WARNING_LINES + 1


def frame(snapshot: Snapshot, info: FrameInfo, max_cols: int, max_rows: int) -> Group:
    """The whole frame, the map drawn on at most (max_cols - 2) x max_rows cells."""
    grid = draw(snapshot, max(1, max_cols - 2), max(1, max_rows))
    parts: list[RenderableType] = [header(snapshot, info), *bordered(grid), legend()]
    parts += [*vehicle_table(snapshot, max_cols), targets_line(snapshot)]
    parts += [free_agents_line(snapshot)] if snapshot.free_agents else []
    parts += [Text(f"! {note}", style="yellow") for note in info.notes[-WARNING_LINES:]]
    return Group(*parts)


def header(snapshot: Snapshot, info: FrameInfo) -> Text:
    time_text = "sim time -" if math.isnan(info.sim_time_s) else f"sim time {info.sim_time_s:.2f} s"
    words = [time_text, f"map {snapshot.width_m:g} x {snapshot.height_m:g} m"]
    words += [f"coordination {info.coordination}"] if info.coordination else []
    return Text("; ".join(words), style="bold")


def bordered(grid: Grid) -> list[Text]:
    """The map's lines between a top and a bottom border, each cell in its style."""
    cols = grid.scale.cols
    scale_note = f" 1 char = {grid.scale.metres_per_col:.3g} m x {grid.scale.metres_per_row:.3g} m "
    top = "┌" + (scale_note if len(scale_note) <= cols else "").ljust(cols, "─") + "┐"
    lines = [Text(top, style=BORDER_STYLE)]
    for chars, styles in zip(grid.chars, grid.styles, strict=True):
        line = Text("│", style=BORDER_STYLE)
        start = 0
        for end in range(1, cols + 1):  # one span per run of a style: rich draws it faster
            if end == cols or styles[end] != styles[start]:
                line.append("".join(chars[start:end]), style=styles[start] or None)
                start = end
        line.append("│", style=BORDER_STYLE)
        lines.append(line)
    lines.append(Text("└" + "─" * cols + "┘", style=BORDER_STYLE))
    return lines


def legend() -> Text:
    """Two lines: what each character means, in its colour."""
    text = Text()
    text.append("".join(ARROWS[::2]), style="bold green")
    text.append(" heading: ")
    for word, style in (("ok", "bold green"), ("degraded", "bold yellow"),
                        ("critical", "bold red")):  # fmt: skip
        text.append(word, style=style)
        text.append(" ")
    text.append(f"{LOST} lost  {BOX} box  {UNKNOWN_BOX} unknown box  {PATH} path  1 zone of 1  ")
    text.append(FREE_AGENT, style="bold bright_red")
    text.append(" free agent\n")
    text.append("targets:")
    for status, mark in TARGET_MARKS.items():
        text.append(" ")
        text.append(mark, style=TARGET_STYLES[status])
        text.append(f" {status}")
    return text


# numbers first, words last: a line cut at the terminal's edge loses the end of a word
VEHICLE_COLUMNS = ("id", "", "x m", "y m", "yaw°", "t s", "± m", "health", "mode", "task")
LEFT_ALIGNED = frozenset({"mode", "task", "health"})


def vehicle_table(snapshot: Snapshot, width: int) -> list[Text]:
    """A line per vehicle under a head line, columns padded to their widest cell and cut at
    `width` characters (no wrapping: a row stays one line). Plain text, not a rich Table:
    that took 14 ms a frame to lay out four rows."""
    rows: list[list[tuple[str, str]]] = []
    for v in sorted(snapshot.vehicles, key=lambda v: v.vehicle_id):
        char, style = vehicle_symbol(v)
        health = (v.health.value if v.alive else "lost") + (
            f" ({', '.join(v.faults)})" if v.faults else ""
        )
        mode = v.mode + (f" ({v.operator} by the operator)" if v.operator else "")
        yaw = "-" if math.isnan(v.yaw_rad) else str(round(math.degrees(v.yaw_rad)))  # not "-0"
        cells = [str(v.vehicle_id), char, _fixed(v.x_m, 2), _fixed(v.y_m, 2), yaw,
                 _fixed(v.stamp_s, 2), _fixed(v.position_std_m, 3), health, mode, v.task_id or "-"]
        styles = ["", style, "", "", "", "", "", style, "", ""]
        rows.append(list(zip(cells, styles, strict=True)))
    head = [(name, "bold") for name in VEHICLE_COLUMNS]
    widths = [max(len(row[k][0]) for row in [head, *rows]) for k in range(len(head))]
    lines = []
    for row in [head, *rows]:
        line = Text()
        for k, (cell, style) in enumerate(row):
            left = VEHICLE_COLUMNS[k] in LEFT_ALIGNED
            line.append("  " if k else "")
            line.append(cell.ljust(widths[k]) if left else cell.rjust(widths[k]), style or None)
        line.rstrip()
        line.truncate(width, overflow="crop")
        lines.append(line)
    return lines


def _fixed(value: float, digits: int) -> str:
    """The value with `digits` decimals, "-" when unknown (nan)."""
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def targets_line(snapshot: Snapshot) -> Text:
    text = Text("targets:" if snapshot.targets else "targets: none")
    for t in snapshot.targets:
        text.append(" ")
        text.append(TARGET_MARKS.get(t.status, "o"), style=TARGET_STYLES.get(t.status, ""))
        unit = f" -> {t.vehicle_id}" if t.vehicle_id else ""
        text.append(f" {t.target_id} {t.status}{unit} ({t.x_m:.2f}, {t.y_m:.2f});")
    return text


def free_agents_line(snapshot: Snapshot) -> Text:
    """Each free agent where it was last seen, and how long ago (sim s)."""
    text = Text("free agents:")
    for agent in sorted(snapshot.free_agents, key=lambda a: a.agent_id):
        where = f"({agent.x_m:.2f}, {agent.y_m:.2f})"
        text.append(f" {agent.agent_id} {where} {agent.age_s:.1f} s ago;")
    return text

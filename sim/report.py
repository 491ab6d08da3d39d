"""What `swarm up` shows a person: live progress and the final summary tables."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.table import Table
from rich.text import Text

from messages.scenario import Scenario
from sim.monitor import RunMonitor
from sim.spotting import SpottingJudge

PLAIN_EVERY_S = 2.0  # wall seconds between progress lines when not on a terminal


class Reporter:
    def __init__(
        self, scenario: Scenario, run_dir: Path, endpoint: str, fleet: str, quiet: bool = False
    ) -> None:
        self.console = Console()
        self.scenario = scenario
        self.quiet = quiet
        self.console.print(
            f"[bold]zenswarm[/bold] scenario [cyan]{scenario.name}[/cyan]: "
            f"{len(scenario.vehicles)} vehicles, {len(scenario.targets)} targets; "
            f"router {endpoint}, fleet {fleet}; logs in {run_dir}"
        )
        self.console.print(f"  (in another shell: swarm status --run {run_dir})")

    def fail(self, reason: str) -> None:
        self.console.print(f"[red]swarm up: {reason}[/red]")

    @contextlib.contextmanager
    def live(self) -> Iterator[_Progress]:
        progress = _Progress(self)
        if self.quiet or not self.console.is_terminal:
            yield progress
            return
        with Live(console=self.console, refresh_per_second=8, transient=True) as live:
            progress.live = live
            yield progress

    def summary(
        self, monitor: RunMonitor, outcome: str, reached: tuple[int, int] | None = None
    ) -> None:
        """The tables (what the bus told), then the outcome line; reached: (targets truly
        reached, targets) from the sim's verdict (None: the monitor's count, said as such)."""
        targets = Table(title="targets")
        for column in (
            "target",
            "appears s",
            "unit",
            "bids (path m)",
            "reached s",
            "time to reach s",
            "path m",
            "travelled m",
            "true error m",
        ):
            targets.add_column(column)
        for t in monitor.targets.values():
            bids = ", ".join(
                f"{v}:{'-' if c is None else f'{c:.2f}'}" for v, c in sorted(t.bids_m.items())
            )
            to_reach = (
                t.reached_s - t.appeared_s
                if t.reached_s is not None and t.appeared_s is not None
                else None
            )
            targets.add_row(
                t.target_id,
                _f(t.appeared_s),
                str(t.vehicle_id or "-"),
                bids or "-",
                _f(t.reached_s),
                _f(to_reach),
                _f(t.path_length_m),
                _f(t.travelled_m),
                _f(t.reach_error_m, 3),
            )
        summary = monitor.summary()
        vehicles = Table(title="vehicles")
        for column in ("vehicle", "mode", "travelled m", "final estimate error m"):
            vehicles.add_column(column)
        for v in summary["vehicles"]:
            vehicles.add_row(
                str(v["vehicle_id"]),
                v["mode"] or "-",
                _f(v["travelled_m"]),
                _f(v["final_estimate_error_m"], 3),
            )
        self.console.print(targets)
        self.console.print(vehicles)
        colour = "green" if outcome == "success" else "red"
        timing = summary["realtime"]["by_sim"]
        if timing:
            self.console.print(_timing_line(timing, summary["realtime"]["overloaded_vehicles"]))
        count, total = reached or (len(monitor.reached()), len(monitor.targets))
        account = "" if reached else " by the vehicles' own account (no verdict from the sim)"
        # late: in real time, the actuations that came after their tick (the sim's measure);
        # in lockstep, the ticks that started on the timeout instead of every answer
        late = sum(t["late"] for t in timing) if timing else summary["late_ticks"]
        self.console.print(
            f"[{colour}]{outcome}[/{colour}]: {count}/{total} "
            f"targets reached{account}{_spotted(monitor.spotting)} "
            f"in {monitor.sim_time_s:.1f} s of sim time "
            f"({late} late ticks, {summary['collisions']} obstacle contacts, "
            f"{summary['vehicle_contact_count']} vehicle contacts{_fenced(monitor, summary)})"
        )


def _fenced(monitor: RunMonitor, summary: dict[str, Any]) -> str:
    """The true positions inside a keep-out zone, for a scenario that has one (sim/fence.py)."""
    if not monitor.scenario.geofence.keep_out:
        return ""
    return f", {summary['fence_violations']} fence violations"


def _spotted(spotting: SpottingJudge) -> str:
    """The count of free agents spotted, for a surveillance scenario (sim/spotting.py)."""
    if not spotting.required:
        return ""
    seen = len(spotting.required & set(spotting.spotted_s))
    return f", {seen}/{len(spotting.required)} free agents spotted"


class _Progress:
    def __init__(self, reporter: Reporter) -> None:
        self.reporter = reporter
        self.live: Live | None = None
        self._printed_events = 0
        self._last_plain = 0.0

    def update(self, monitor: RunMonitor) -> None:
        console = self.reporter.console
        if self.reporter.quiet:
            return
        if self.live is not None:
            self.live.update(self._table(monitor))
        for event in monitor.events[self._printed_events :]:
            console.print(event)
        self._printed_events = len(monitor.events)
        now = time.monotonic()
        if self.live is None and now - self._last_plain >= PLAIN_EVERY_S:
            self._last_plain = now
            console.print(self._line(monitor))

    def _line(self, monitor: RunMonitor) -> str:
        found = sum(1 for t in monitor.targets.values() if t.appeared_s is not None)
        return (
            f"t={monitor.sim_time_s:6.1f} s  targets found {found}/{len(monitor.targets)}"
            f"  reached {len(monitor.reached())}/{len(monitor.targets)}"
        )

    def _table(self, monitor: RunMonitor) -> Table:
        table = Table(title=Text(self._line(monitor)), show_edge=False)
        for column in ("vehicle", "mode", "task", "x m", "y m", "left m"):
            table.add_column(column)
        for vehicle_id, state in sorted(monitor.states.items()):
            table.add_row(
                str(vehicle_id),
                state.mode.value,
                state.task_id or "-",
                f"{state.x_m:.2f}",
                f"{state.y_m:.2f}",
                f"{state.path_remaining_m:.2f}",
            )
        return table


def _timing_line(timing: list[dict[str, Any]], overloaded: list[int]) -> str:
    """One line on how the agents met their deadlines (the sim's measure)."""
    late = sum(t["late"] for t in timing)
    missed = sum(t["missed"] for t in timing)
    answered = sum(t["answered"] for t in timing)
    p50 = sorted(t["latency_p50_ms"] for t in timing)[len(timing) // 2]
    p99 = max(t["latency_p99_ms"] for t in timing)
    return (
        f"deadlines: {answered} actuations, {late} late, {missed} ticks missed; "
        f"sensors to actuation median {p50:.1f} ms (median agent), p99 {p99:.1f} ms (worst "
        f"agent); overloaded by their own account: {overloaded or 'none'}"
    )


def _f(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"

"""The MDMTSP benchmark as published (Barreto, Prodhon, Tuzun sets; LKH-3 best known values).

Read in place from `$ZENSWARM_DATA/mtsp/mdmtsp` or `../shared/data/mtsp/mdmtsp` (see
`tests.oracles.data_dir`); never copied into the project.

`.dat` files: line 1 the number of customers n, line 2 the number of depots m, then m depot
lines `x y`, then n customer lines `x y` (blank lines and anything after them, such as the
capacities and demands of the location-routing originals, are ignored). Each depot has one
vehicle, which may stay unused; each used vehicle makes a closed tour from its depot; the
objective is the total length (min-sum).

Distance convention of each set, settled by decoding the published LKH-3 tours
(`TOURS/<set>/<name>.<length>.tour`, tours of the Oberlin et al. ATSP transform: nodes
1..m the depots, m+1..m+n the customers, m+n+1..m+n+m the depots' copies that close their
routes) and comparing their lengths with the published values (`tour_length`, tested in
tests/central/test_mdmtsp_data.py):
- Barreto: plain Euclidean; the results table gives it to one decimal (LKH's tour files
  hold it x100 and rounded per leg, which is why its "LKH" column differs in the last digit).
- Prodhon and Tuzun: each leg is ceil(100 x Euclidean), an integer; values are integers.
- Or117-14-f (Barreto, no best known value): not plain Euclidean (its published tour measures
  77616 so, against LKH's 8345.2); left unsettled, printed without a gap.
The Tuzun table gives LKH-3's values only (no separate best known column); they are used as
the best known values. Its P122122 has no published tour, and P133112 two (the shorter is
taken).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from central.assignment.routes import RoutingProblem, distances

SETS = ("Barreto", "Prodhon", "Tuzun")
# the results tables name the files by these spellings (a typo in the Barreto table)
TABLE_NAMES = {"Gaspelle36-f-f": "Gaspelle36-5-f"}
RESULT_FILES = {
    "Barreto": "Results_for_Barreto_instances.txt",
    "Prodhon": "Results_for_Prodhon_instances.txt",
    "Tuzun": "Results_for_Tuzon_instances.txt",
}


@dataclass(frozen=True)
class Instance:
    """depot_xy: (m, 2); customer_xy: (n, 2); in the file's units."""

    name: str
    set_name: str
    depot_xy: np.ndarray
    customer_xy: np.ndarray


def read_dat(path: Path, set_name: str) -> Instance:
    """One `.dat` file; ValueError naming the file if it is not in the format above."""
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    try:
        customers, depots = int(rows[0][0]), int(rows[1][0])
        xy = np.array([[float(v) for v in row[:2]] for row in rows[2 : 2 + depots + customers]])
    except (IndexError, ValueError) as err:
        raise ValueError(f"{path}: not an MDMTSP .dat file ({err})") from None
    if xy.shape != (depots + customers, 2):
        raise ValueError(f"{path}: expected {depots + customers} coordinate lines")
    return Instance(path.stem, set_name, xy[:depots], xy[depots:])


def leg_lengths(set_name: str, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
    """Leg lengths under the set's convention (see the module docstring)."""
    plain = distances(a_xy, b_xy)
    return plain if set_name == "Barreto" else np.ceil(100.0 * plain)


def routing_problem(instance: Instance) -> RoutingProblem:
    """Closed tours from each depot (one vehicle each) over the customers."""
    start = leg_lengths(instance.set_name, instance.depot_xy, instance.customer_xy)
    between = leg_lengths(instance.set_name, instance.customer_xy, instance.customer_xy)
    return RoutingProblem(start, between, start.copy())


def best_known(folder: Path, set_name: str) -> dict[str, float]:
    """Instance name -> best known value from the set's results table. Barreto and Prodhon
    rows are `name BKS LKH gap` (instances marked "-" have none and are left out); Tuzun rows
    are `name n m LKH`, whose LKH-3 value is the best known there."""
    row = (
        r"\s*(\S+)\s+\d+\s+\d+\s+([\d.]+)\s*$"
        if set_name == "Tuzun"
        else r"\s*(\S+)\s+([\d.]+)\s+[\d.]+\s+-?[\d.]+\s*$"
    )
    values = {}
    for line in (folder / "RESULTS" / RESULT_FILES[set_name]).read_text().splitlines():
        match = re.match(row, line)
        if match:
            name = TABLE_NAMES.get(match.group(1), match.group(1))
            values[name] = float(match.group(2))
    return values


def instances(folder: Path, set_name: str) -> list[Instance]:
    return [read_dat(p, set_name) for p in sorted((folder / "DAT" / set_name).glob("*.dat"))]


def tour_routes(path: Path, depots: int, customers: int) -> list[list[int]]:
    """Routes (customer indices per depot) of a published LKH-3 tour of the ATSP transform."""
    text = path.read_text().split("TOUR_SECTION", 1)[1].split()
    nodes = [int(v) for v in text if v not in ("-1", "EOF")]
    if sorted(nodes) != list(range(1, customers + 2 * depots + 1)):
        raise ValueError(f"{path}: not a tour of {customers} customers and {depots} depots")
    first = nodes.index(1)
    nodes = nodes[first:] + nodes[:first]
    routes: list[list[int]] = [[] for _ in range(depots)]
    depot = 0
    for node in nodes:
        if node <= depots:
            depot = node - 1
        elif node <= depots + customers:
            routes[depot].append(node - depots - 1)
    return routes


def tour_files(folder: Path, set_name: str) -> dict[str, tuple[Path, int]]:
    """Instance name -> (tour file, the length in its name, in the transform's units); of
    two tours for one instance (Tuzun P133112 has two), the shorter."""
    found: dict[str, tuple[Path, int]] = {}
    for path in sorted((folder / "TOURS" / set_name).glob("*.tour")):
        name, length = path.name.split(".")[:2]
        if name not in found or int(length) < found[name][1]:
            found[name] = (path, int(length))
    return found


def rounded_like_table(set_name: str, value: float) -> float:
    """A length as the results table prints it: one decimal (Barreto) or an integer."""
    return round(value, 1) if set_name == "Barreto" else float(math.floor(value + 0.5))

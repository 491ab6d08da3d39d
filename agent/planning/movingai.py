"""MovingAI benchmark files: `.map` grids and `.scen` query lists (Sturtevant 2012).

`.map`: a header (`type octile`, `height H`, `width W`, `map`) then H rows of W characters;
`.`, `G` and `S` are free, `@`, `O`, `T` and `W` are blocked. CRLF line ends are accepted.
`.scen`: `version 1`, then one query per line: bucket, map name, width, height, start x,
start y, goal x, goal y, optimal length (8-connected, diagonal sqrt(2), no corner cutting).
x is the column and y the row, row 0 being the first line of the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

FREE = frozenset(".GS")
BLOCKED = frozenset("@OTW")


class MapFormatError(ValueError):
    """A .map or .scen file that does not follow the format; the message names file and line."""


@dataclass(frozen=True)
class Query:
    bucket: int
    start: tuple[int, int]  # (row, col)
    goal: tuple[int, int]
    optimal_length: float


def parse_map(text: str, source: str = "<map>") -> np.ndarray:
    """The blocked cells of a .map text: bool (height, width), True = blocked."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").rstrip("\n").split("\n")
    header: dict[str, str] = {}
    row0 = None
    for number, line in enumerate(lines[:8]):
        word = line.strip().split()
        if word and word[0] == "map":
            row0 = number + 1
            break
        if len(word) == 2:
            header[word[0]] = word[1]
    if row0 is None or "height" not in header or "width" not in header:
        raise MapFormatError(f"{source}: expected a header with height, width and 'map'")
    try:
        height, width = int(header["height"]), int(header["width"])
    except ValueError:
        raise MapFormatError(f"{source}: height and width must be integers") from None
    rows = lines[row0 : row0 + height]
    if len(rows) < height:
        raise MapFormatError(f"{source}: {height} rows announced, {len(rows)} found")
    blocked = np.zeros((height, width), dtype=bool)
    for index, row in enumerate(rows):
        if len(row) < width:
            raise MapFormatError(
                f"{source}: line {row0 + index + 1} has {len(row)} of {width} cells"
            )
        unknown = set(row[:width]) - FREE - BLOCKED
        if unknown:
            raise MapFormatError(
                f"{source}: line {row0 + index + 1}: unknown terrain {sorted(unknown)}"
            )
        blocked[index] = [char in BLOCKED for char in row[:width]]
    return blocked


def load_map(path: str | Path) -> np.ndarray:
    path = Path(path)
    return parse_map(path.read_text(encoding="ascii", errors="replace"), str(path))


def load_scen(path: str | Path) -> list[Query]:
    """The queries of a .scen file, in file order."""
    path = Path(path)
    queries = []
    lines = path.read_text(encoding="ascii", errors="replace").splitlines()
    for number, line in enumerate(lines, start=1):
        fields = line.split("\t") if "\t" in line else line.split()
        if not fields or fields[0] == "version":
            continue
        try:
            bucket = int(fields[0])
            sx, sy, gx, gy = (int(v) for v in fields[4:8])
            optimal = float(fields[8])
        except (ValueError, IndexError):
            raise MapFormatError(f"{path}: line {number}: not a scenario line") from None
        queries.append(Query(bucket, (sy, sx), (gy, gx), optimal))
    return queries

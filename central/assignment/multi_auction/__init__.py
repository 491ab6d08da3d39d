"""Improved auction for more targets than units (paper IV.B), replacing the GA in real time.

A package by kind of work: `construction` (the sequential auction), `intra_route` (2-opt,
or-opt), `inter_route` (relocate, exchange, 2-opt*, split into an empty route, merge of whole
routes), `reassign` (whole routes to the units that drive them best), `search` (local search
and the ruin-and-recreate metaheuristic), on the primitives of `kernels` and the leg matrix of
`legs`. `solve.solve_multi_auction` is the entry point.

Closed tours: besides the moves above, what brings min-sum tours to within about 1 % of
LKH-3's best known values on the Barreto set (tests/bench/bench_mdmtsp.py) is the merge of a
whole route into another (its cycle cut at any leg, maybe reversed), tried when nothing else
gains, and a looser acceptance of the escape phase for min-sum (5 %). Chosen over an LKH-style
k-opt on a giant tour because it fits the existing route arrays and moves, keeps every unit's
own start and end, and the figures reached the goal; a 2-opt* with reversed heads was tried
and gained nothing on these sets, so it is not here.

Compiled by numba and cached on disk; numba's cache does not follow calls across files, so
after editing a kernel delete this folder's __pycache__ (or the callers keep the old one).
"""

from central.assignment.multi_auction.legs import finite_costs, leg_matrix
from central.assignment.multi_auction.solve import solve_multi_auction

__all__ = ["finite_costs", "leg_matrix", "solve_multi_auction"]

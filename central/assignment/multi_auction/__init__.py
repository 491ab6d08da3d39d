"""Improved auction for more targets than units (paper IV.B), replacing the GA in real time.

A package by kind of work: `construction` (the sequential auction), `intra_route` (2-opt,
or-opt), `inter_route` (relocate, exchange, 2-opt*, split into an empty route, merge of whole
routes), `reassign` (whole routes to the units that drive them best), `search` (local search
and the ruin-and-recreate metaheuristic), on the primitives of `kernels` and the leg matrix of
`legs`. `solve.solve_multi_auction` is the entry point.
"""

from central.assignment.multi_auction.legs import finite_costs, leg_matrix
from central.assignment.multi_auction.solve import solve_multi_auction

__all__ = ["finite_costs", "leg_matrix", "solve_multi_auction"]

"""Measuring shell of the avoidance benchmark: wall-clock timing and the ORCA peer (pyrvo).

Not a pure core (it reads a clock and imports a peer library), so it lives beside the pure
package, not in it; `swarm bench avoidance` (agent/avoidance/bench_cli.py) drives it.
"""

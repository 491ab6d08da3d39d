"""One vehicle's tick as stages, each a module with typed inputs and outputs and no transport:

    estimate -> map and plan -> track (carrot) -> avoid -> control -> diagnose

agent/node.py calls them in this order; agent/mission.py holds the modes they move between.
"""

NS = 1_000_000_000  # nanoseconds per second: stamps are sim/vehicle time in ns

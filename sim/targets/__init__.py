"""Moving targets (free agents) and the vehicles' detection sensors, paper section II.C.3."""

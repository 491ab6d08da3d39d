"""Surveillance by the idle units: area division and the reactions to a new target (paper II.C.4)."""

"""Surveillance by the idle units: area division, patrol reactions (paper II.C.4)."""

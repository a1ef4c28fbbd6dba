"""Deprecated location of :mod:`wetgran.simulate.guard`; kept for one release."""

from __future__ import annotations

import warnings

from .simulate.guard import (
    GUARD_COLUMNS,
    INSTABILITY_ERRORS,
    RATE_CHECKS,
    GuardSample,
    RateCheck,
    apply_rate_checks,
    decide,
    deck_variables,
    lammps_failure,
    last_check,
    overlap_bound,
    read_guard_file,
    rupture_distance,
)
from .simulate.series import Violation

__all__ = [
    "GUARD_COLUMNS",
    "INSTABILITY_ERRORS",
    "RATE_CHECKS",
    "GuardSample",
    "RateCheck",
    "Violation",
    "apply_rate_checks",
    "decide",
    "deck_variables",
    "lammps_failure",
    "last_check",
    "overlap_bound",
    "read_guard_file",
    "rupture_distance",
]

warnings.warn("wetgran.guard is deprecated: import from wetgran.simulate.guard (Violation "
              "from wetgran.simulate.series)", DeprecationWarning, stacklevel=2)

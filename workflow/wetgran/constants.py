"""Physical constants and numbers of the paper that the package uses in several places.

Each is defined here once; the modules that use one import it from here.
"""

from __future__ import annotations

__all__ = ["PAPER_B", "PAPER_B_ERR", "PHI_RCP", "PHI_SHEAR_BANDS"]

PHI_RCP: float = 0.84
"""Random close packing of the 1:1 bidisperse disk mixture (paper, Fig. 3): the upper
bound of a packing fraction and the ``phi_rcp`` of Eqs. 6 and 7."""

PHI_SHEAR_BANDS: float = 0.54
"""Below this packing fraction the disks may condense into shear bands, which makes the
yield stress depend on the history (paper, Fig. 3)."""

PAPER_B: float = 9.1
"""Prefactor ``B`` of Eq. 7 reported in the paper."""

PAPER_B_ERR: float = 1.1
"""Its uncertainty."""

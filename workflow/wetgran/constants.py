"""Physical constants and numbers of the paper that the package uses in several places.

Each is defined here once; the modules that use one import it from here.
"""

from __future__ import annotations

__all__ = ["PAPER_B", "PAPER_B_ERR", "PHI_RCP", "PHI_RCP_3D", "PHI_SHEAR_BANDS"]

PHI_RCP: float = 0.84
"""Random close packing of the 1:1 bidisperse disk mixture (paper, Fig. 3): the upper
bound of a packing fraction and the ``phi_rcp`` of Eqs. 6 and 7."""

PHI_RCP_3D: float = 0.640
"""Random close packing (jamming) of the 1:1 bidisperse *sphere* mixture of diameter ratio
1.4, measured by wetgran with the compression that makes the packings
(:mod:`wetgran.simulate.jamming`): the onset of jamming ``phi_J = 0.6404 +- 0.0005``
(standard error over 4 seeds; seed scatter 0.0010) of N = 1000 frictionless spheres
under ``build_packing``'s protocol (dry, ``C = 300``, ``n = 1/2``, the box compressed in
1000 steps), rounded to three decimals; ``python benchmarks/bench_jamming.py``, stored in
``benchmarks/results/bench_jamming.json``.  It is the upper bound of a packing fraction
in three dimensions.  (O'Hern, Silbert, Liu and Nagel, Phys. Rev. E 68, 011306 (2003),
found 0.646 for this mixture extrapolated to large N.)"""

PHI_SHEAR_BANDS: float = 0.54
"""Below this packing fraction the disks may condense into shear bands, which makes the
yield stress depend on the history (paper, Fig. 3)."""

PAPER_B: float = 9.1
"""Prefactor ``B`` of Eq. 7 reported in the paper."""

PAPER_B_ERR: float = 1.1
"""Its uncertainty."""

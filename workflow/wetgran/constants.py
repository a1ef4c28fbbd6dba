"""Physical constants and numbers of the paper that the package uses in several places.

Each is defined here once; the modules that use one import it from here, and
:func:`phi_rcp_of` is the one rule that picks the ``phi_rcp`` of Eqs. 6 and 7.
"""

from __future__ import annotations

__all__ = ["PAPER_B", "PAPER_B_ERR", "PHI_RCP", "PHI_RCP_3D", "PHI_SHEAR_BANDS", "phi_rcp_of"]

PHI_RCP: float = 0.84
"""Random close packing of the 1:1 bidisperse disk mixture (paper, Fig. 3): the upper
bound of a packing fraction of disks and their ``phi_rcp`` of Eqs. 6 and 7
(:func:`phi_rcp_of`)."""

PHI_RCP_3D: float = 0.640
"""Random close packing (jamming) of the 1:1 bidisperse *sphere* mixture of diameter ratio
1.4, measured by wetgran with the compression that makes the packings
(:mod:`wetgran.simulate.jamming`): the onset of jamming ``phi_J = 0.6404 +- 0.0005``
(standard error over 4 seeds; seed scatter 0.0010) of N = 1000 frictionless spheres
under ``build_packing``'s protocol (dry, ``C = 300``, ``n = 1/2``, the box compressed in
1000 steps), rounded to three decimals; ``python benchmarks/bench_jamming.py``, stored in
``benchmarks/results/bench_jamming.json``.  It is the upper bound of a packing fraction
in three dimensions and the ``phi_rcp`` of Eqs. 6 and 7 for spheres (:func:`phi_rcp_of`).
(O'Hern, Silbert, Liu and Nagel, Phys. Rev. E 68, 011306 (2003), found 0.646 for this
mixture extrapolated to large N.)"""

PHI_SHEAR_BANDS: float = 0.54
"""Below this packing fraction the disks may condense into shear bands, which makes the
yield stress depend on the history (paper, Fig. 3)."""

PAPER_B: float = 9.1
"""Prefactor ``B`` of Eq. 7 reported in the paper."""

PAPER_B_ERR: float = 1.1
"""Its uncertainty."""


def phi_rcp_of(dimension: int) -> float:
    """The ``phi_rcp`` of Eqs. 6 and 7 for grains of ``dimension``: the one rule.

    :data:`PHI_RCP` (0.84, the paper's) for disks, :data:`PHI_RCP_3D` (0.640, measured
    by wetgran's packing protocol) for spheres.  Every reduction that fits Eqs. 6 and 7
    or bounds them by ``phi_rcp`` (a sweep's ``/phase_diagram``, the report, the
    export) takes it from here, through :attr:`wetgran.scene.Scene.phi_rcp`.

    Friction and restitution do not change it: the jamming fraction of the
    *frictionless* mixture is the reference of Eq. 6 for every friction.  That is a
    choice, not a law: frictional packings jam at lower packing fractions (spheres
    from 0.64 at ``mu = 0`` down to about 0.55 for large ``mu``; Silbert, Soft Matter
    6, 2918 (2010)), so the divergence of Eq. 6 at ``phi_rcp`` lies above the
    frictional jamming point, and a fit with a free ``phi_rcp``
    (:func:`wetgran.reduce.scaling.fit_eq7_free`) is how a map of a frictional scene
    measures its own.

    Parameters
    ----------
    dimension : int
        2 (disks) or 3 (spheres).

    Raises
    ------
    ValueError
        For any other dimension.
    """
    if dimension == 2:
        return PHI_RCP
    if dimension == 3:
        return PHI_RCP_3D
    raise ValueError(f"dimension = {dimension!r} is not one of 2, 3: give 2 (disks) or 3 "
                     "(spheres)")

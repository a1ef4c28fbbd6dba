"""The geometry of the 1:1 mixture of disks (or spheres): radii, cutoff, number of
particles, packing fraction.

In two dimensions the packing fraction is an area fraction, ``sum_i pi R_i^2 / L^2``;
in three (``dimension=3``) a volume fraction, ``sum_i (4/3) pi R_i^3 / L^3``."""

import math

__all__ = ["interaction_cutoff", "n_particles", "radii", "realised_phi"]


def radii(size_ratio: float, mean_diameter: float) -> tuple[float, float]:
    """Return the radii of the small and large disks of the 1:1 mixture.

    The mean diameter of a 1:1 mixture is ``D = (2 R_s + 2 R_l) / 2 = R_s + R_l``
    and ``R_l = size_ratio * R_s``, hence ``R_s = D / (1 + size_ratio)``.

    Parameters
    ----------
    size_ratio
        ``R_large / R_small`` (1.4 in the paper).
    mean_diameter
        Mean disk diameter ``D`` (the length unit of the paper).

    Returns
    -------
    tuple of float
        ``(R_small, R_large)``.
    """
    r_small = mean_diameter / (1.0 + size_ratio)
    return r_small, size_ratio * r_small


def interaction_cutoff(size_ratio: float, mean_diameter: float, eps: float, Fc: float) -> float:
    """Return the largest centre distance at which two disks interact.

    Two large disks touch at ``2 R_large``; a capillary bridge of constant force
    ``Fc`` and energy ``eps`` ruptures at the surface separation ``eps / Fc``.

    Parameters
    ----------
    size_ratio, mean_diameter
        Disk geometry, see :func:`radii`.
    eps
        Capillary bridge energy (0 for dry disks).
    Fc
        Capillary force; must be positive when ``eps > 0``.

    Returns
    -------
    float
        ``2 R_large + eps / Fc`` (``2 R_large`` when ``eps == 0``).
    """
    _, r_large = radii(size_ratio, mean_diameter)
    rupture = 0.0 if eps == 0 else eps / Fc
    return 2.0 * r_large + rupture


def _pair_area(size_ratio: float, mean_diameter: float) -> float:
    """Area of one small plus one large disk."""
    r_small, r_large = radii(size_ratio, mean_diameter)
    return math.pi * (r_small**2 + r_large**2)


def _pair_volume(size_ratio: float, mean_diameter: float) -> float:
    """Volume of one small plus one large sphere."""
    r_small, r_large = radii(size_ratio, mean_diameter)
    return 4.0 / 3.0 * math.pi * (r_small**3 + r_large**3)


def _pair_content(size_ratio: float, mean_diameter: float, dimension: int) -> float:
    """Area (2D) or volume (3D) of one small plus one large particle."""
    if dimension == 2:
        return _pair_area(size_ratio, mean_diameter)
    if dimension == 3:
        return _pair_volume(size_ratio, mean_diameter)
    raise ValueError(f"dimension = {dimension!r} is not one of 2, 3: give dimension=2 "
                     "(disks) or dimension=3 (spheres)")


def n_particles(phi: float, length: float, size_ratio: float = 1.4,
                mean_diameter: float = 1.0, dimension: int = 2) -> int:
    """Return the number of disks of a 1:1 mixture at packing fraction ``phi``.

    ``phi = sum_i pi R_i^2 / L^2`` with ``N/2`` small and ``N/2`` large disks,
    so ``N/2 = phi L^2 / (pi (R_s^2 + R_l^2))``, rounded to the nearest integer
    (at least 1).  The realised packing fraction (:func:`realised_phi`) differs
    from ``phi`` by at most ``pi (R_s^2 + R_l^2) / (2 L^2)`` (0.002 for the
    paper's L = 20, D = 1).

    Parameters
    ----------
    phi
        Target packing fraction.
    length
        Side of the square box.
    size_ratio, mean_diameter
        Disk geometry, see :func:`radii`.
    dimension
        2 (disks in an ``L x L`` box, the default) or 3: spheres in an ``L x L x L``
        box, ``N/2 = phi L^3 / ((4/3) pi (R_s^3 + R_l^3))``.

    Returns
    -------
    int
        Even number of disks, at least 2.
    """
    content = _pair_content(size_ratio, mean_diameter, dimension)
    pairs = max(1, round(phi * length**dimension / content))
    return 2 * pairs


def realised_phi(n: int, length: float, size_ratio: float = 1.4,
                 mean_diameter: float = 1.0, dimension: int = 2) -> float:
    """Return the packing fraction of ``n`` disks (1:1 mixture) in a box of side ``length``.

    Parameters
    ----------
    n
        Even number of disks, e.g. from :func:`n_particles`.
    length, size_ratio, mean_diameter, dimension
        As in :func:`n_particles`.

    Returns
    -------
    float
        ``(n / 2) pi (R_s^2 + R_l^2) / L^2`` (in 3D ``(n / 2) (4/3) pi (R_s^3 + R_l^3) / L^3``).

    Raises
    ------
    ValueError
        If ``n`` is odd or not positive.
    """
    if n < 2 or n % 2:
        raise ValueError(f"n = {n!r} is not a positive even number: a 1:1 mixture needs "
                         "pairs of disks; choose e.g. n_particles(phi, length)")
    return (n // 2) * _pair_content(size_ratio, mean_diameter, dimension) / length**dimension


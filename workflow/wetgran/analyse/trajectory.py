"""Trajectory analysis with MDAnalysis: velocity profile and bridge coordination.

The shear decks write LAMMPS custom dumps (``id type radius x y z vx vy vz``).
:class:`VelocityProfile` bins the streamwise velocity ``v_x`` across the
gradient direction ``y``; under homogeneous Lees-Edwards shear it is linear,
``v_x = rate (y - y_lo)``, and a profile far from that line flags shear
banding.  :class:`Coordination` counts contacts (``s <= 0``) and the pairs
close enough to hold a bridge (``s <= s_c``) per particle.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from MDAnalysis import Universe
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.lib.distances import capped_distance

from .banding import BANDING_THRESHOLD

__all__ = ["Coordination", "ProfileSummary", "VelocityProfile", "load_dump"]



def load_dump(path: str | Path) -> Universe:
    """Open a LAMMPS dump of the shear decks as an MDAnalysis Universe."""
    return Universe(
        str(path), format="LAMMPSDUMP", lammps_coordinate_convention="unscaled",
        additional_columns=["radius"],
    )


@dataclass(frozen=True)
class ProfileSummary:
    """Summary of a velocity profile.

    Attributes
    ----------
    slope : float
        Least-squares slope d v_x / d y (compare with the imposed rate).
    max_deviation : float
        Largest deviation of the bins from the imposed line, over rate * L_y.
    banded : bool
        ``max_deviation > BANDING_THRESHOLD``.
    """

    slope: float
    max_deviation: float
    banded: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain types for JSON and HDF5 attributes."""
        return {"slope": self.slope, "max_deviation": self.max_deviation,
                "banded": bool(self.banded)}


class VelocityProfile(AnalysisBase):
    """Time-averaged streamwise velocity across the gradient direction.

    Parameters
    ----------
    universe
        From :func:`load_dump`.
    rate
        Imposed shear rate; the reference line is ``rate * (y - y_lo)``.
    nbins
        Number of bins in ``y``.

    Attributes
    ----------
    results.y : ndarray
        Bin centres, relative to the bottom of the box.
    results.vx : ndarray
        Mean ``v_x`` per bin.
    results.summary : ProfileSummary
    results.vx_frames : ndarray
        Mean ``v_x`` per bin in each frame, shape ``(n_frames, nbins)`` (NaN in an
        empty bin): the samples of the profile's own sampling error
        (:mod:`wetgran.analyse.banding`).
    results.count_frames : ndarray
        Particles per bin in each frame, the same shape.
    results.steps : ndarray
        Time step of each frame.
    """

    def __init__(self, universe: Universe, rate: float, nbins: int = 10, **kwargs: Any) -> None:
        super().__init__(universe.trajectory, **kwargs)
        if nbins < 2:
            raise ValueError(f"nbins = {nbins} is below 2: a profile needs at least two bins")
        self._atoms = universe.atoms
        self._rate = float(rate)
        self._nbins = nbins

    def _prepare(self) -> None:
        self._sum = np.zeros(self._nbins)
        self._count = np.zeros(self._nbins)
        self._ly = 0.0
        self._frame_sum: list[np.ndarray] = []
        self._frame_count: list[np.ndarray] = []
        self._steps: list[int] = []

    def _single_frame(self) -> None:
        ts = self._ts
        if not ts.has_velocities:
            raise ValueError("the dump has no velocities: write vx vy vz (shear_rate.lmp does)")
        ly = float(ts.triclinic_dimensions[1, 1])
        y = np.mod(self._atoms.positions[:, 1], ly)
        k = np.minimum((y / ly * self._nbins).astype(int), self._nbins - 1)
        frame_sum = np.bincount(k, weights=self._atoms.velocities[:, 0], minlength=self._nbins)
        frame_count = np.bincount(k, minlength=self._nbins)
        self._sum += frame_sum
        self._count += frame_count
        self._ly = ly
        self._frame_sum.append(frame_sum)
        self._frame_count.append(frame_count)
        self._steps.append(int(ts.data.get("step", ts.frame)))

    def _conclude(self) -> None:
        ly = self._ly
        y = (np.arange(self._nbins) + 0.5) * ly / self._nbins
        vx = np.divide(self._sum, self._count, out=np.full(self._nbins, np.nan),
                       where=self._count > 0)
        ok = np.isfinite(vx)
        slope = float(np.polyfit(y[ok], vx[ok], 1)[0]) if ok.sum() >= 2 else float("nan")
        span = abs(self._rate) * ly
        # the profile is defined up to a uniform drift: compare after removing the mean
        line = self._rate * y
        resid = (vx - vx[ok].mean()) - (line - line[ok].mean())
        dev = float(np.nanmax(np.abs(resid)) / span) if span > 0 else float("nan")
        self.results.y = y
        self.results.vx = vx
        sums = np.reshape(self._frame_sum, (-1, self._nbins))
        counts = np.reshape(self._frame_count, (-1, self._nbins)).astype(float)
        self.results.vx_frames = np.divide(sums, counts, out=np.full(sums.shape, np.nan),
                                           where=counts > 0)
        self.results.count_frames = counts
        self.results.steps = np.asarray(self._steps, dtype=np.int64)
        self.results.summary = ProfileSummary(slope=slope, max_deviation=dev,
                                              banded=bool(dev > BANDING_THRESHOLD))


class Coordination(AnalysisBase):
    """Mean number of contacts and of bridge-capable pairs per particle.

    Parameters
    ----------
    universe
        From :func:`load_dump` (needs the ``radius`` column).
    s_c
        Rupture distance ``eps / Fc``.
    dimension
        2 (disks, the default: the z coordinates are ignored) or 3 (spheres).

    Attributes
    ----------
    results.z_contact : float
        Mean number of touching neighbours (s <= 0) per particle.
    results.z_bridge_max : float
        Mean number of neighbours with s <= s_c per particle: an upper bound of
        the bridge coordination (bridges are hysteretic, so the exact number
        comes from the pair style's counter).
    """

    def __init__(self, universe: Universe, s_c: float, dimension: int = 2,
                 **kwargs: Any) -> None:
        super().__init__(universe.trajectory, **kwargs)
        self._atoms = universe.atoms
        self._sc = float(s_c)
        self._flat = dimension == 2

    def _prepare(self) -> None:
        self._contacts: list[float] = []
        self._close: list[float] = []

    def _single_frame(self) -> None:
        radius = np.asarray(self._ts.data["radius"], dtype=float)
        pos = self._atoms.positions.astype(np.float64)
        box = self._ts.dimensions.copy()
        if self._flat:
            pos[:, 2] = 0.0
            box[2] = max(box[2], 10.0 * radius.max())
        pairs, dist = capped_distance(pos, pos, 2 * radius.max() + self._sc, box=box)
        keep = pairs[:, 0] < pairs[:, 1]
        pairs, dist = pairs[keep], dist[keep]
        s = dist - radius[pairs[:, 0]] - radius[pairs[:, 1]]
        n = len(radius)
        self._contacts.append(2.0 * np.count_nonzero(s <= 0.0) / n)
        self._close.append(2.0 * np.count_nonzero(s <= self._sc) / n)

    def _conclude(self) -> None:
        self.results.z_contact = float(np.mean(self._contacts))
        self.results.z_bridge_max = float(np.mean(self._close))

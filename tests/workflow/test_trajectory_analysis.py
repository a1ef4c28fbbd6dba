"""Direct tests of :mod:`wetgran.trajectory` on dumps with known answers.

The package reads the custom dumps of ``shear_rate.lmp`` (``id type radius x
y z vx vy vz``, default ``%g`` format) with :func:`wetgran.trajectory.load_dump`
and runs :class:`~wetgran.trajectory.VelocityProfile` and
:class:`~wetgran.trajectory.Coordination` on the Universe.  Here the same
kind of dump is written by the real LAMMPS (``write_dump``, one frame per
configuration, triclinic box as under ``fix deform``) for configurations
built so that the answer is known: velocity profiles whose bin means, slope
and deviation from the imposed line follow from the construction, and disks
whose contacts and near misses are placed pair by pair, across the periodic
and the tilted (Lees-Edwards) boundaries too.

Tolerances: a ``%g`` dump keeps 6 significant digits and MDAnalysis stores
coordinates and velocities in single precision, so quantities read back
agree with the construction to a few 1e-6 relative to their scale; 1e-5 is
used.  Gaps are placed at least 2e-3 from the thresholds ``s = 0`` and
``s = s_c``, far beyond that round-off.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import wetgran.analyse.trajectory as tj

MakeLmp = Callable[..., Any]

TOL = 1e-5
"""Relative tolerance of quantities read back from a ``%g`` dump in single precision."""


@dataclass(frozen=True)
class Frame:
    """One dump frame: a 2D triclinic box and its disks.

    Attributes
    ----------
    lo, hi
        Lower and upper box bounds ``(x, y)``.
    xy
        Tilt of the box.
    x, v
        Positions and velocities ``(N, 2)``, inside the (tilted) box.
    radius
        Radii ``(N,)``.
    """

    lo: tuple[float, float]
    hi: tuple[float, float]
    xy: float
    x: NDArray[np.float64]
    v: NDArray[np.float64]
    radius: NDArray[np.float64]

    @property
    def ly(self) -> float:
        """Box height."""
        return self.hi[1] - self.lo[1]


def write_dump(make_lmp: MakeLmp, path: Path, frames: list[Frame],
               columns: str = "id type radius x y z vx vy vz") -> Path:
    """Write ``frames`` as a LAMMPS custom dump with LAMMPS's own ``write_dump``.

    One LAMMPS instance holds the disks; for each frame it takes the frame's
    tilt, positions, velocities and radii and appends a frame with the
    columns of ``shear_rate.lmp`` in the default format.  All frames must
    have the same atoms and box bounds.
    """
    first = frames[0]
    lmp = make_lmp()
    lmp.commands_string(f"""
units lj
dimension 2
atom_style sphere
atom_modify map array
boundary p p p
region box prism {first.lo[0]!r} {first.hi[0]!r} {first.lo[1]!r} {first.hi[1]!r} -0.5 0.5 \
{first.xy!r} 0 0
create_box 1 box
""")
    for xk in first.x:
        lmp.command(f"create_atoms 1 single {xk[0]:.17g} {xk[1]:.17g} 0.0")
    assert lmp.get_natoms() == len(first.x)
    for frame in frames:
        lmp.command(f"change_box all xy final {frame.xy:.17g}")
        for k, (xk, vk, rk) in enumerate(zip(frame.x, frame.v, frame.radius, strict=True)):
            lmp.command(f"set atom {k + 1} x {xk[0]:.17g} y {xk[1]:.17g} vx {vk[0]:.17g} "
                        f"vy {vk[1]:.17g} diameter {2.0 * rk:.17g}")
        lmp.command(f"write_dump all custom {path} {columns} modify sort id append yes")
    return path


def analyse(path: Path, analysis: type, *args: Any, **kwargs: Any) -> Any:
    """Run ``analysis`` on the dump at ``path`` as
    :func:`wetgran.orchestrate.executor._profiles` does."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analysis(tj.load_dump(path), *args, **kwargs).run()


# ------------------------------------------------------------- velocity profile

RATE = 0.1
"""Imposed shear rate of the profile tests."""

BOX_LO, BOX_HI = (-1.0, 2.0), (7.0, 10.0)
"""Box of the profile tests: 8 x 8, bottom at y = 2 (bin centres are relative to it)."""

NBINS = 8
"""Bins of the profile, as :func:`wetgran.orchestrate.executor._profiles` uses."""

OFFSETS = (-0.35, -0.2, -0.05, 0.05, 0.2, 0.35)
"""Positions of the disks of a bin relative to its centre, in bin heights:
symmetric, so that the mean y of a bin is its centre."""

DRIFT = 0.37
"""Uniform x velocity added to every profile, in units of RATE * L_y (the profile
is defined up to a uniform drift)."""


@dataclass(frozen=True)
class Profile:
    """A velocity profile built bin by bin, with its designed deviation.

    Attributes
    ----------
    excess
        ``excess(y, k)``: v_x of a disk at height ``y`` (from the bottom) in
        bin ``k``, minus the imposed line ``RATE * y``, in units of RATE * L_y.
    deviation
        The deviation the construction gives, max over bins of the residual
        after removing the mean, in units of RATE * L_y.
    """

    excess: Callable[[NDArray[np.float64], int], NDArray[np.float64]]
    deviation: float


def layer(dev: float) -> Profile:
    """Linear profile with bin 5 faster by ``b``: residual ``b (1 - 1/NBINS)`` there."""
    b = dev / (1.0 - 1.0 / NBINS)
    return Profile(lambda y, k: np.full_like(y, b if k == 5 else 0.0), dev)


PLUG = Profile(lambda y, k: np.where(k < NBINS // 2, -0.5, 0.5) - y / (BOX_HI[1] - BOX_LO[1]),
               7.0 / 16.0)
"""Two blocks moving as solids at -1/2 and +1/2 of RATE * L_y, sheared only
between them.  Bin k has centre (k + 1/2) L_y / 8, so the residual of bin 3 is
-1/2 + 1/16 of RATE * L_y: deviation 7/16."""

PROFILES = {
    "linear": Profile(lambda y, k: np.zeros_like(y), 0.0),
    "layer-0.15": layer(0.15),
    "layer-0.25": layer(0.25),
    "plug": PLUG,
}
"""Cases by data: a homogeneous shear, a faster layer on either side of
:data:`wetgran.trajectory.BANDING_THRESHOLD` = 0.2, and the plug flow."""


def profile_frames(profile: Profile, rng: np.random.Generator) -> tuple[list[Frame], NDArray]:
    """Two frames of ``profile`` with antithetic noise, and the bin means by construction.

    Each bin holds one disk per :data:`OFFSETS`; its v_x is ``RATE * y +
    excess`` plus the drift, plus noise of 0.3 RATE * L_y that is ``+eta`` in
    the first frame and ``-eta`` in the second (so only their time average
    is the profile), and v_y is noise.  The tilt differs between the frames,
    as under shear.

    Returns
    -------
    frames, means
        The frames and the time-averaged v_x per bin, from the construction
        (mean over the disks placed in the bin).
    """
    ly = BOX_HI[1] - BOX_LO[1]
    h = ly / NBINS
    span = RATE * ly
    ys, vxs, means = [], [], []
    for k in range(NBINS):
        y = (k + 0.5 + np.array(OFFSETS)) * h
        vx = RATE * y + span * (profile.excess(y, k) + DRIFT)
        ys.append(y)
        vxs.append(vx)
        means.append(vx.mean())
    y = np.concatenate(ys)
    vx = np.concatenate(vxs)
    n = len(y)
    eta = rng.normal(0.0, 0.3 * span, size=n)
    vy = rng.normal(0.0, 0.1 * span, size=n)
    frames = []
    for sign, xy in ((1.0, 1.3), (-1.0, -2.1)):
        x = BOX_LO[0] + xy * y / ly + rng.uniform(0.0, BOX_HI[0] - BOX_LO[0], size=n)
        pos = np.column_stack([x, BOX_LO[1] + y])
        vel = np.column_stack([vx + sign * eta, vy])
        frames.append(Frame(BOX_LO, BOX_HI, xy, pos, vel, np.full(n, 0.3)))
    return frames, np.array(means)


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_velocity_profile(make_lmp: MakeLmp, tmp_path: Path, name: str) -> None:
    """Bins, slope, deviation and banding verdict of profiles with known answers.

    Expected, from the construction: the bin centres ``(k + 1/2) L_y / 8``
    above the bottom of the box (not above y = 0); the time-averaged v_x of
    each bin as the mean over the disks placed in it (the noise cancels only
    in the average of the two frames); the least-squares slope of those
    means against the centres (closed form, sum of products over sum of
    squares); the largest residual from the imposed line after removing the
    mean, over RATE * L_y, equal to the designed deviation (0 for the
    homogeneous shear, 0.15 and 0.25 for a faster layer, 7/16 for the plug
    flow, whose slope is also 32/21 RATE in closed form); banded exactly when
    that deviation exceeds 0.2.  The slope of the linear profile is RATE.

    Fails when the threshold is off by a factor 2 either way (the 0.15 or
    the 0.25 layer is misjudged), when only the last frame enters the
    average, or when the drift is not removed, checked.
    """
    frames, means = profile_frames(PROFILES[name], np.random.default_rng(7))
    path = write_dump(make_lmp, tmp_path / "traj.lammpstrj", frames)
    analysis = analyse(path, tj.VelocityProfile, rate=RATE, nbins=NBINS)
    assert analysis.n_frames == len(frames)
    res = analysis.results

    ly = BOX_HI[1] - BOX_LO[1]
    span = RATE * ly
    centres = (np.arange(NBINS) + 0.5) * ly / NBINS
    np.testing.assert_allclose(res.y, centres, rtol=TOL)
    np.testing.assert_allclose(res.vx, means, rtol=0, atol=TOL * span)
    dy, dv = centres - centres.mean(), means - means.mean()
    slope = float(np.sum(dy * dv) / np.sum(dy * dy))
    resid = dv - RATE * dy
    deviation = float(np.abs(resid).max() / span)
    assert deviation == pytest.approx(PROFILES[name].deviation, abs=1e-12)
    summary = res.summary
    assert summary.slope == pytest.approx(slope, rel=TOL, abs=TOL * RATE)
    assert summary.max_deviation == pytest.approx(deviation, abs=TOL)
    assert summary.banded == (deviation > 0.2)
    if name == "linear":
        assert summary.slope == pytest.approx(RATE, rel=TOL)
    if name == "plug":
        assert summary.slope == pytest.approx(32.0 / 21.0 * RATE, rel=TOL)
    assert summary.to_dict() == {"slope": summary.slope, "max_deviation": summary.max_deviation,
                                 "banded": summary.banded}


def test_velocity_profile_needs_velocities(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """A dump without ``vx vy vz`` is refused with the package's message, as is a single bin.

    Fails when either check is removed, checked (without its own check the
    profile fails later with MDAnalysis's ``NoDataError``, whose message
    lacks the advice, so the message is matched in full).
    """
    frames, _ = profile_frames(PROFILES["linear"], np.random.default_rng(7))
    path = write_dump(make_lmp, tmp_path / "novel.lammpstrj", frames[:1],
                      columns="id type radius x y z")
    with pytest.raises(ValueError, match="the dump has no velocities: write vx vy vz"):
        analyse(path, tj.VelocityProfile, rate=RATE)
    with pytest.raises(ValueError, match="nbins = 1"):
        analyse(path, tj.VelocityProfile, rate=RATE, nbins=1)


# ------------------------------------------------------------------ coordination

SC = 0.05
"""Rupture distance of the coordination tests."""

COORD_LO, COORD_HI = (0.0, 0.0), (10.0, 10.0)
"""Box of the coordination tests."""

COORD_XY = 3.0
"""Tilt of the first frame; the second has tilt 0."""


@dataclass(frozen=True)
class Placed:
    """A pair of disks placed at surface gap ``s``, its kind known by construction.

    Attributes
    ----------
    a, b
        Centres of the two disks (``b`` may lie outside the box: it is
        wrapped into the box by the tilted box vectors of the frame).
    ra, rb
        Radii.
    label
        What the pair is in the frame: ``contact`` (s <= 0), ``bridge``
        (0 < s <= s_c) or ``apart`` (s > s_c), across which boundary.
    """

    a: tuple[float, float]
    b: tuple[float, float]
    ra: float
    rb: float
    label: str


def pair_at(a: tuple[float, float], direction: float, ra: float, rb: float, s: float,
            label: str) -> Placed:
    """Two disks with surface gap ``s``, the second at angle ``direction`` from the first."""
    d = ra + rb + s
    b = (a[0] + d * np.cos(direction), a[1] + d * np.sin(direction))
    return Placed(a, b, ra, rb, label)


def coordination_pairs() -> list[Placed]:
    """The placed pairs, for the box with tilt :data:`COORD_XY`; all others are far apart.

    * a bidisperse contact in the interior (radii 0.4 and 0.7, s = -0.01);
    * a contact across the x boundary (s = -0.004);
    * a contact across the y boundary: the partner above the top is the image
      shifted by the tilt (s = -0.006);
    * a near miss that can hold a bridge (s = s_c / 2), one across the y
      boundary (s = 0.8 s_c), a pair just beyond s_c (s = 1.5 s_c), and a
      bidisperse near miss (s = 0.02, radii 0.4 and 0.7).
    """
    r, xy = 0.5, COORD_XY
    return [
        pair_at((2.0, 2.0), 0.3, 0.4, 0.7, -0.01, "contact"),
        pair_at((9.8, 0.6), 0.1, r, r, -0.004, "contact across x"),
        pair_at((5.0 + xy * 0.97, 9.7), 1.4, r, r, -0.006, "contact across tilted y"),
        pair_at((2.0, 5.0), 1.9, r, r, 0.5 * SC, "bridge"),
        pair_at((2.5 + xy * 0.035, 0.35), -1.2, r, r, 0.8 * SC, "bridge across tilted y"),
        pair_at((5.0, 3.0), 0.0, r, r, 1.5 * SC, "apart"),
        pair_at((3.5, 7.5), 2.5, 0.4, 0.7, 0.02, "bridge, bidisperse"),
    ]


def wrap(p: NDArray[np.float64], xy: float) -> NDArray[np.float64]:
    """Positions wrapped into the periodic box of :data:`COORD_LO`, tilt ``xy``."""
    lx, ly = COORD_HI[0] - COORD_LO[0], COORD_HI[1] - COORD_LO[1]
    p = p.copy()
    ny = np.floor((p[:, 1] - COORD_LO[1]) / ly)
    p[:, 1] -= ny * ly
    p[:, 0] -= ny * xy
    xmin = COORD_LO[0] + xy * (p[:, 1] - COORD_LO[1]) / ly
    p[:, 0] -= np.floor((p[:, 0] - xmin) / lx) * lx
    return p


def coordination_frames() -> tuple[list[Frame], list[list[str]]]:
    """The disks of :func:`coordination_pairs` in the tilted box, then in the untilted one.

    The second frame has the same positions, wrapped along x into the box
    of tilt 0 (a translation by L_x, which keeps every pair's nearest image
    but one across y): the pairs placed across the tilted y boundary are
    then far apart.  Returns the frames and, per frame, the label of each
    placed pair (disks 2k and 2k + 1).
    """
    pairs = coordination_pairs()
    pos = wrap(np.array([p for q in pairs for p in (q.a, q.b)]), COORD_XY)
    radius = np.array([r for q in pairs for r in (q.ra, q.rb)])
    tilted = Frame(COORD_LO, COORD_HI, COORD_XY, pos, np.zeros_like(pos), radius)
    flat = Frame(COORD_LO, COORD_HI, 0.0, wrap(pos, 0.0), np.zeros_like(pos), radius)
    labels = [q.label for q in pairs]
    flat_labels = ["apart (image lost with the tilt)" if "tilted y" in label else label
                   for label in labels]
    return [tilted, flat], [labels, flat_labels]


def all_gaps(frame: Frame) -> Iterator[tuple[int, int, float]]:
    """Surface gap of every pair ``i < j``, nearest of the 5 x 5 periodic images."""
    lx, ly = frame.hi[0] - frame.lo[0], frame.ly
    shifts = [(i * lx + j * frame.xy, j * ly) for i in range(-2, 3) for j in range(-2, 3)]
    n = len(frame.radius)
    for i in range(n):
        for j in range(i + 1, n):
            d = frame.x[j] - frame.x[i]
            r = min(float(np.hypot(d[0] + sx, d[1] + sy)) for sx, sy in shifts)
            yield i, j, r - frame.radius[i] - frame.radius[j]


def test_coordination_frames_are_as_designed() -> None:
    """The placed pairs are the only interacting ones, with their designed gaps.

    Brute force over periodic images, independent of MDAnalysis: placed pair
    k of a frame is disks 2k and 2k + 1, with a gap at least 2e-3 on the
    side of the thresholds its label says; every other pair is farther apart
    than s_c + 0.1.  Fails when a disk is placed near another pair, or a
    pair across the tilted y boundary is still in range without the tilt,
    checked (the assertion lists the gaps).
    """
    frames, labels = coordination_frames()
    for frame, frame_labels in zip(frames, labels, strict=True):
        gaps = {(i, j): s for i, j, s in all_gaps(frame)}
        for k, label in enumerate(frame_labels):
            s = gaps.pop((2 * k, 2 * k + 1))
            kind = label.split()[0].rstrip(",")
            if kind == "contact":
                assert s <= -2e-3, (frame.xy, label, s)
            elif kind == "bridge":
                assert 2e-3 <= s <= SC - 2e-3, (frame.xy, label, s)
            else:
                assert s >= SC + 2e-3, (frame.xy, label, s)
        closest = sorted(gaps.items(), key=lambda kv: kv[1])[:3]
        assert closest[0][1] > SC + 0.1, (frame.xy, closest)


def expected_coordination(frame: Frame) -> tuple[float, float]:
    """Mean contacts and mean neighbours within s_c per disk, by brute force."""
    gaps = np.array([s for _, _, s in all_gaps(frame)])
    n = len(frame.radius)
    return 2.0 * np.count_nonzero(gaps <= 0.0) / n, 2.0 * np.count_nonzero(gaps <= SC) / n


def test_coordination_counts(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """Contact and bridge-capable counts of hand-placed pairs, frame by frame and averaged.

    The tilted frame has 3 contacts (one in the interior between disks of
    different radii, one across the x boundary, one across the tilted y
    boundary) and 3 further pairs within s_c (one across the tilted y
    boundary, one bidisperse) among 14 disks: z_contact = 6/14,
    z_bridge_max = 12/14.  The same positions in the box of tilt 0 lose the
    two pairs placed across y, whose partners are images shifted by the
    tilt: 4/14 and 8/14.  The counts come from the labels of the
    construction and are checked against a brute-force count over periodic
    images (:func:`expected_coordination`); a dump of both frames gives
    their mean.

    Fails when the periodic boundary is ignored, when the tilt is ignored
    (an orthogonal box), when the gap uses one disk's radius for both, or
    when the bridge range is 2 s_c, checked.
    """
    frames, labels = coordination_frames()
    n = len(frames[0].radius)
    counts = []
    for k, (frame, frame_labels) in enumerate(zip(frames, labels, strict=True)):
        contacts = sum(label.startswith("contact") for label in frame_labels)
        close = contacts + sum(label.startswith("bridge") for label in frame_labels)
        z = (2.0 * contacts / n, 2.0 * close / n)
        assert expected_coordination(frame) == pytest.approx(z, abs=1e-15)
        counts.append(z)
        path = write_dump(make_lmp, tmp_path / f"frame{k}.lammpstrj", [frame])
        res = analyse(path, tj.Coordination, SC).results
        assert (res.z_contact, res.z_bridge_max) == pytest.approx(z, abs=1e-12), frame.xy
    assert n == 14
    np.testing.assert_allclose(counts, [(6 / 14, 12 / 14), (4 / 14, 8 / 14)], rtol=0, atol=1e-15)

    both = analyse(write_dump(make_lmp, tmp_path / "both.lammpstrj", frames),
                   tj.Coordination, SC).results
    assert both.z_contact == pytest.approx(np.mean([c[0] for c in counts]), abs=1e-12)
    assert both.z_bridge_max == pytest.approx(np.mean([c[1] for c in counts]), abs=1e-12)

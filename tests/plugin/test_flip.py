"""Lees-Edwards shear stays exact at the box flips of ``fix deform ... flip yes``.

LAMMPS 22 Jul 2025 loses the ``remap v`` velocity shift of an atom that sits
outside the box through y at a flip step: ``FixDeform::pre_exchange()`` wraps
it with ``Domain::remap()``, which leaves velocities alone, before
``Domain::pbc()`` (which would shift v_x by ``h_rate[5]`` = erate * L_y) sees
it.  ``fix flip/remap`` (created by ``pair_style hertz/capillary`` by itself)
wraps such atoms as ``pbc()`` does, with the shift, in ``post_integrate``.

How the tests see it.  A flip changes only how the same sheared lattice is
represented, so a run with ``flip yes`` must equal the same run with
``flip no`` (the tilt then grows without bound) to round-off; and a run must
not depend on the neighbor skin, which only decides *when* an atom that left
the box is wrapped.  An atom that crosses y during the flip step itself is
hit at any skin; a large skin (several D, dilute gas) puts many atoms outside
the box at each flip.  Each test first checks that its case was reached (the
fix counts the atoms it corrected), and a positive control runs the same
comparison on plain LAMMPS and shows that it fails there.

Tolerances as in ``test_correctness.py``: equivalent runs differ by
round-off amplified by the chaotic dynamics; a missed shift changes one
velocity by erate * L_y, i.e. by O(1) to O(10) here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import correctness_decks as decks
from correctness_decks import Shear

GAS_STEPS = 2200
"""Steps of the dilute-gas runs (erate 0.5, L = 40: five flips, see :data:`FLIP_STEPS`)."""

DENSE_STEPS = 1600
"""Steps of the dense cohesive run of the issue (erate 0.5, 8 flips)."""

GAS_RTOL = 1e-9
"""Temperature agreement of equivalent gas runs (round-off, few collisions)."""

DENSE_POS_ATOL = 1e-6
"""Unwrapped positions of the dense runs at two skins (the issue's bound; seen: 8e-9)."""

REMAP = 0.5 * 40.0
"""The gas's ``remap v`` shift erate * L_y."""

PAIR_STYLES = {
    "zero": ["atom_style atomic", None, "pair_style zero 1.0", "pair_coeff * *"],
    "gran/hertz/history": [
        "atom_style sphere",
        "comm_modify vel yes",
        "pair_style gran/hertz/history 1000.0 NULL 0.0 NULL 0.0 0",
        "pair_coeff * *",
    ],
    "hertz/capillary": [
        "atom_style sphere",
        "comm_modify vel yes",
        "pair_style hertz/capillary exponent 1.5",
        "pair_coeff * * 1000.0 1.0 0.05",
    ],
}
"""Interactions of the dilute gas (atom style, comm, pair style, coefficients)."""


@dataclass(frozen=True)
class Gas:
    """A dilute sheared 2D gas: 400 unit disks at area fraction 0.2, T = 25
    (thermal speed 5, streaming speeds 0 to 20): many disks cross y at flip steps.

    Parameters
    ----------
    pair
        Key of :data:`PAIR_STYLES`.
    flip
        ``flip yes`` or ``flip no`` of ``fix deform``.
    correction
        Define ``fix flip/remap`` (for ``hertz/capillary``: False adds
        ``flip_remap no`` to the pair style; True relies on the style).
    skin
        Neighbor skin (several D: atoms stay outside the box for long).
    integrator
        Style of the time-integration fix (``nve``, or ``nve/gear`` for
        ``test_gear.py``).
    """

    pair: str = "zero"
    flip: bool = True
    correction: bool = True
    skin: float = 3.0
    integrator: str = "nve"


GAS_DT = 0.0045
"""Time step of the gas: the tilt (0.09 per step) never lands exactly on a flip threshold."""


def gas_flip_steps() -> tuple[int, ...]:
    """Steps at which ``fix deform`` flips the gas box.

    The tilt after step n is erate * L_y * dt * n (less the flips so far,
    multiples of L_x = 40); once it exceeds L_x / 2 at step n, the box flips
    in ``pre_exchange`` of step n + 1.
    """
    tilt = 0.5 * 40.0 * GAS_DT * np.arange(GAS_STEPS + 1)
    return tuple(int(np.argmax(tilt > (k + 0.5) * 40.0)) + 1
                 for k in range(int((tilt[-1] / 40.0) - 0.5) + 1) if tilt[-1] > (k + 0.5) * 40.0)


FLIP_STEPS = gas_flip_steps()
"""Flip steps of the gas (224, 669, ... at dt = 0.0045: five flips)."""


def gas_deck(g: Gas, workdir: Path) -> decks.Stage:
    """Deck of the sheared gas: per-step trace, and per-atom dumps around every flip.

    The run is cut into pieces ``run N start 0 stop GAS_STEPS pre no`` so that
    ``fix deform`` interpolates the tilt as in one long run and no set-up
    wraps the atoms between pieces; ``before<k>.dump`` and ``after<k>.dump``
    hold id, y, vx, vy one step before and at flip step ``k``.
    """
    atom_style, comm, pair_style, pair_coeff = PAIR_STYLES[g.pair]
    if g.pair == "hertz/capillary" and not g.correction:
        pair_style += " flip_remap no"
    wrapped = "f_HERTZ_CAPILLARY_FLIP_REMAP" if g.pair == "hertz/capillary" else "f_flip"
    cmds = [
        "units lj",
        "dimension 2",
        atom_style,
        "boundary p p p",
        *([comm] if comm else []),
        "region box prism 0 40 0 40 -0.5 0.5 0 0 0",
        "create_box 1 box",
        "create_atoms 1 random 400 4928 NULL overlap 1.0 maxtry 100",
        *(["set group all diameter 1.0", "set group all density 1.0"]
          if atom_style == "atom_style sphere" else ["mass 1 1.0"]),
        "velocity all create 25.0 87287 loop geom",
        # streaming profile matching the shear: U_x = erate * y
        "velocity all ramp vx 0.0 20.0 y 0.0 40.0 sum yes units box",
        pair_style,
        pair_coeff,
        f"neighbor {g.skin!r} bin",
        "neigh_modify every 1 delay 0 check yes",
        f"timestep {GAS_DT!r}",
        "compute tdef all temp/deform",
        f"fix nve all {g.integrator}",
        f"fix shear all deform 1 xy erate 0.5 remap v flip {'yes' if g.flip else 'no'}",
        "fix 2d all enforce2d",
        *(["fix flip all flip/remap"] if g.correction and g.pair != "hertz/capillary" else []),
        f"variable nwrap equal {wrapped if g.correction else 0}",
        "variable xy equal xy",
        "thermo_modify norm no",
        f"fix trace all ave/time 1 1 1 v_xy c_tdef v_nwrap file {workdir / 'gas.trace'} "
        'format " %.17g"',
    ]
    done = 0
    for k, flip in enumerate(FLIP_STEPS):
        pre = "yes" if done == 0 else "no"
        cmds += [
            f"run {flip - 1 - done} start 0 stop {GAS_STEPS} pre {pre} post no",
            *snapshot(workdir / f"before{k}.dump"),
            f"run 1 start 0 stop {GAS_STEPS} pre no post no",
            *snapshot(workdir / f"after{k}.dump"),
        ]
        done = flip
    return cmds + [f"run {GAS_STEPS - done} start 0 stop {GAS_STEPS} pre no"]


def snapshot(path: Path) -> decks.Stage:
    """Per-atom id, y, vx, vy (sorted by id) and the box bottom ylo, written to ``path``."""
    return [
        f"write_dump all custom {path} id y vx vy modify sort id format float %.17g",
        f'print "$(ylo:%.17g)" file {path}.ylo screen no',
    ]


@dataclass(frozen=True)
class GasRun:
    """Trace of a gas run and its atoms one step before and at each flip.

    Attributes
    ----------
    trace
        Columns step, xy, temp (``compute temp/deform``), nwrap (atoms corrected).
    before, after
        Per flip: an (N, 4) array id, y - ylo, vx, vy.
    """

    trace: dict[str, NDArray[np.float64]]
    before: list[NDArray[np.float64]]
    after: list[NDArray[np.float64]]

    def peculiar_jump(self, erate: float = 0.5) -> NDArray[np.float64]:
        """Largest change per flip of any atom's velocity relative to the shear flow.

        ``u_x = v_x - erate (y - ylo)`` is unchanged when an atom is wrapped
        through y with its velocity shift (y by -L_y, v_x by -erate L_y)
        and changes by erate L_y = 20 when the shift is lost.
        """
        def u(a: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.column_stack([a[:, 2] - erate * a[:, 1], a[:, 3]])

        return np.array([np.max(np.abs(u(a) - u(b))) for b, a in zip(self.before, self.after,
                                                                       strict=True)])


def read_atoms(path: Path) -> NDArray[np.float64]:
    """A :func:`snapshot`: id, y - ylo, vx, vy."""
    lines = path.read_text().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
    table = np.array([[float(v) for v in line.split()] for line in lines[start:]])
    table[:, 1] -= float(Path(f"{path}.ylo").read_text())
    return table


def run_gas(g: Gas, workdir: Path) -> GasRun:
    """Run :class:`Gas` ``g``."""
    workdir.mkdir(parents=True, exist_ok=True)
    decks.run([gas_deck(g, workdir)], workdir)
    table = np.loadtxt(workdir / "gas.trace", comments="#", ndmin=2)
    # a piece's first sample repeats the last of the one before: keep one per step
    _, first = np.unique(table[:, 0], return_index=True)
    trace = dict(zip(("step", "xy", "temp", "nwrap"), table[first].T, strict=True))
    n = len(FLIP_STEPS)
    return GasRun(trace, [read_atoms(workdir / f"before{k}.dump") for k in range(n)],
                  [read_atoms(workdir / f"after{k}.dump") for k in range(n)])


def flip_count(trace: dict[str, NDArray[np.float64]]) -> int:
    """Number of flips in a trace (steps at which the tilt dropped)."""
    return int(np.count_nonzero(np.diff(trace["xy"]) < 0.0))


# ------------------------------------------------------------------------ tests


def test_plain_lammps_loses_the_remap_at_flips(tmp_path: Path) -> None:
    """Positive control: the LAMMPS behaviour this module corrects is there.

    The interaction-free gas (``pair_style zero``), with no correction: the
    atoms outside the box at a flip keep a velocity off by erate * L_y = 20,
    so the temperature differs from the same run with ``flip no`` from the
    first flip on.  If a LAMMPS release fixes this, this test fails, and
    ``fix flip/remap`` becomes a no-op that can be retired.
    """
    flipped = run_gas(Gas(correction=False), tmp_path / "flip")
    straight = run_gas(Gas(correction=False, flip=False), tmp_path / "noflip")
    assert flip_count(flipped.trace) == 5 and flip_count(straight.trace) == 0
    rel = np.abs(flipped.trace["temp"] - straight.trace["temp"]) / straight.trace["temp"]
    # one lost shift of 20 among 400 atoms at T = 25 moves T by ~0.4 %
    assert rel.max() > 1e-3, f"flip yes and flip no agree to {rel.max():.2g} without correction"
    first = int(flipped.trace["step"][np.argmax(rel > 1e-9)])
    assert first in FLIP_STEPS, f"runs part at step {first}, not at a flip"
    assert flipped.peculiar_jump().max() > 0.75 * REMAP


def test_interaction_free_gas_exact_with_the_correction(tmp_path: Path) -> None:
    """``pair_style zero`` gas + ``fix flip/remap``: flip yes equals flip no at every step.

    Without interactions there is no chaos to amplify round-off, so the
    temperature relative to the flow must agree to 1e-9 at all 2200 steps,
    through 5 flips, and the fix must have corrected atoms.
    """
    flipped = run_gas(Gas(), tmp_path / "flip")
    straight = run_gas(Gas(flip=False), tmp_path / "noflip")
    assert flip_count(flipped.trace) == 5
    assert flipped.trace["nwrap"][-1] >= 3, "too few atoms outside the box at flips"
    np.testing.assert_allclose(flipped.trace["temp"], straight.trace["temp"], rtol=GAS_RTOL,
                               atol=0)


@pytest.mark.parametrize("correction", [True, False], ids=["corrected", "plain-lammps"])
@pytest.mark.parametrize("pair", list(PAIR_STYLES))
def test_velocities_continuous_across_flips(tmp_path: Path, pair: str, correction: bool) -> None:
    """Dilute sheared gas, skin 3 D: every velocity is continuous across every flip.

    Each atom's velocity relative to the shear flow may change in one step
    only by its force (up to ~3 here, in the hardest collisions seen) and
    by erate v_y dt (< 0.1); a lost ``remap v`` shift changes it by
    erate L_y = 20.  With the correction (made by ``hertz/capillary``
    itself, by ``fix flip/remap`` for the others) the largest change at any
    flip stays below 6, the flow temperature changes by less than 1 % across each flip, and
    atoms were corrected (the case was reached).  On plain LAMMPS
    (``pair_style ... flip_remap no``, or no fix) the same test sees jumps
    of about 20.
    """
    assert_continuous_across_flips(run_gas(Gas(pair=pair, correction=correction), tmp_path),
                                   correction)


def assert_continuous_across_flips(out: GasRun, correction: bool) -> None:
    """The checks of :func:`test_velocities_continuous_across_flips` on a gas run.

    With ``correction``: 5 flips, at least 3 atoms corrected, velocity jumps
    relative to the flow below 0.3 erate L_y and temperature jumps below 1 %
    at every flip; without: a jump above 0.75 erate L_y (the lost shift).
    """
    assert flip_count(out.trace) == 5
    jumps = out.peculiar_jump()
    if correction:
        assert out.trace["nwrap"][-1] >= 3, "too few atoms outside the box at flips"
        assert jumps.max() < 0.3 * REMAP, f"velocity jumps {jumps} at flips {FLIP_STEPS}"
        temp = out.trace["temp"]
        k = np.searchsorted(out.trace["step"], FLIP_STEPS)
        dtemp = np.abs(temp[k] - temp[k - 1]) / temp[k - 1]
        assert dtemp.max() < 0.01, f"temperature jumps {dtemp} at flips"
    else:
        assert jumps.max() > 0.75 * REMAP, f"plain LAMMPS: no lost remap seen ({jumps})"


DENSE = Shear(erate=0.5, nx=6, ny=12, temperature=0.1)
"""The cohesive bidisperse system of ``test_correctness.py`` in a tall box,
sheared at erate 0.5 (a flip every 58 steps) and hot enough that disks cross
y during flip steps."""


def dense_run(p: Shear, workdir: Path, nprocs: int = 1) -> tuple[dict, dict, float]:
    """Run :data:`DENSE`-like ``p``; returns trace, end snapshot and atoms corrected."""
    wrapped = "f_HERTZ_CAPILLARY_FLIP_REMAP" if p.flip_remap else "0"
    stage = (
        decks.shear_deck(p)
        + decks.observe(workdir, "run")
        + [f"variable nwrap equal {wrapped}", f"run {DENSE_STEPS}", "run 0 post no"]
        + decks.snapshot(workdir, "end")
        + [f'print "${{nwrap}}" file {workdir / "nwrap"} screen no']
    )
    decks.run([stage], workdir, nprocs)
    return (decks.read_trace(workdir / "run.trace"), decks.read_dump(workdir / "end.dump"),
            float((workdir / "nwrap").read_text()))


@pytest.mark.parametrize(
    ("flip_remap", "nprocs"),
    [
        pytest.param(True, 1, id="corrected"),
        pytest.param(True, 2, marks=pytest.mark.mpi, id="corrected-2ranks-ysplit"),
        pytest.param(False, 1, id="plain-lammps"),
    ],
)
def test_dense_shear_independent_of_skin(tmp_path: Path, flip_remap: bool, nprocs: int) -> None:
    """The issue's case: the same script at skin 0.3 and 0.01 gives the same run.

    168 cohesive disks, erate 0.5, 1600 steps through 27 flips.  With the
    correction: the same bridges formed and ruptured at every step, the
    same dissipated energy, unwrapped positions to 1e-6 and velocities to
    1e-6; on 2 ranks the skin-0.3 run is split along y (``processors 1 2 1``),
    the shear direction.  With ``flip_remap no`` (plain LAMMPS) the two skins
    must differ: the test detects the LAMMPS behaviour.
    """
    p = replace(DENSE, flip_remap=flip_remap)
    big_p = replace(p, skin=0.3, processors="1 2 1" if nprocs == 2 else p.processors)
    big = dense_run(big_p, tmp_path / "skin0.3", nprocs)
    small = dense_run(replace(p, skin=0.01), tmp_path / "skin0.01")
    assert flip_count(big[0]) >= 20
    for tr in (big[0], small[0]):
        assert tr["formed"][-1] - tr["formed"][0] >= 100 and tr["ruptured"][-1] >= 100
    counts_equal = all(np.array_equal(big[0][c], small[0][c]) for c in ("formed", "ruptured"))
    dpos = max(float(np.max(np.abs(big[1][c] - small[1][c]))) for c in ("xu", "yu"))
    dvel = max(float(np.max(np.abs(big[1][c] - small[1][c]))) for c in ("vx", "vy"))
    ddiss = float(np.max(np.abs(big[0]["dissipated"] - small[0]["dissipated"])))
    if flip_remap:
        assert big[2] >= 1 and small[2] >= 1, "no atom crossed y at a flip: case not reached"
        assert counts_equal, "bridge events differ between skins"
        assert dpos < DENSE_POS_ATOL and dvel < DENSE_POS_ATOL, (dpos, dvel)
        assert ddiss < 1e-9 * float(small[0]["dissipated"].max())
    else:
        assert not (counts_equal and dpos < DENSE_POS_ATOL and dvel < DENSE_POS_ATOL), (
            "plain LAMMPS gave the same run at both skins: the test does not see the flip bug"
        )


@pytest.mark.parametrize(
    ("command", "message"),
    [
        ("fix f all flip/remap extra", r"takes no arguments"),
        ("pair_style hertz/capillary flip_remap", r"'flip_remap' needs a value"),
        ("pair_style hertz/capillary flip_remap maybe", r"[Ee]xpected boolean"),
    ],
)
def test_flip_remap_bad_input(make_lmp, command: str, message: str) -> None:
    """Bad arguments give a clear error."""
    lmp = make_lmp()
    lmp.commands_list(decks.bad_input_base())
    with pytest.raises(Exception, match=message):
        lmp.command(command)

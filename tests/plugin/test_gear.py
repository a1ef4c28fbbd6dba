"""``fix nve/gear``: the paper's fifth-order Gear predictor-corrector, in real LAMMPS runs.

The fix keeps ``atom->x`` as r_0 and ``atom->v`` as r_1/dt and stores the
scaled derivatives r_2..r_5 per atom (readable as ``f_ID[1..12]``).  The
tests check

* the trajectory against an independent NumPy Gear integrator
  (:meth:`reference.System.run_gear`) on the disks of :mod:`test_trajectory`,
  with contacts, bridge formations and ruptures: the bridge rule is applied at
  the predicted positions, where the forces are evaluated;
* the order of accuracy on a smooth problem, against ``fix nve``;
* that the per-atom history survives restart files, sorting, migration between
  MPI ranks, box flips and wraps through y with the Lees-Edwards velocity
  shift of ``fix deform ... remap v``, and a change of the time step;
* ``fix enforce2d``, and the errors for rRESPA, a second integrator on the same
  atoms and extra arguments.

The sheared systems are those of :mod:`test_correctness` (same decks, same
tolerances, reasons given there), with ``fix integrate all nve/gear``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY

import correctness_decks as decks
from correctness_decks import Shear
from lammps_helpers import atom_array, by_id, global_vector, peratom_compute
from test_correctness import (
    FLIPPING,
    LOST_WARNING,
    NSTEPS,
    POS_ATOL,
    Output,
    assert_invariant,
    assert_meaningful,
    assert_same_run,
    flip_steps,
    load,
    neighbor_builds,
    ranks,
    shear_stage,
)
from test_flip import Gas, assert_continuous_across_flips, run_gas
from test_trajectory import DISKS, initial_state, start_lammps

MakeLmp = Callable[..., Any]

GEAR = "nve/gear"
ROUND_OFF = 1e-10
"""Runs that differ only in the order of floating-point sums (a restart file read
back in another atom order, sorting) agree to round-off, amplified by the chaotic
dynamics: measured <= 3e-13 in positions after 500 steps (see
:mod:`test_correctness` for the amplification); 1e-10 keeps a margin of 300 while
a lost or misplaced derivative changes positions by > 1e-6 within a few steps."""


# ------------------------------------------------------------ vs NumPy reference


def test_trajectory_matches_numpy_gear(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """Positions along 400 steps equal the NumPy Gear integrator to 1e-10.

    The eleven disks of :mod:`test_trajectory` (collisions, a bridge that
    ruptures on the rebound, a bound pair, a three-body collision), one
    ``run 400`` (every new run would apply the bridge rule once more at the
    corrected positions), unwrapped positions dumped every 25 steps.  The
    reference evaluates the bridge rule and the forces at the predicted
    positions, as the fix and the pair style must; the bridge counters must
    equal its counts exactly.  The two sides differ by round-off only (other
    summation order), amplified by the collisions as in the Verlet test
    (measured: ~1e-13); a bridge event one step off changes positions by
    ~Fc dt^2 / m ~ 3e-5.
    """
    dt, nsteps, every = 0.005, 400, 25
    lmp = start_lammps(make_lmp, tmp_path, dt, integrator=GEAR)
    dump = tmp_path / "gear.dump"
    lmp.commands_string(
        f"""
dump traj all custom {every} {dump} id c_xu[1] c_xu[2] c_xu[3]
dump_modify traj sort id format float %.17g
run {nsteps}
"""
    )
    frames = read_frames(dump, len(DISKS))
    assert len(frames) == nsteps // every + 1
    ref = initial_state()
    worst = 0.0
    for k, frame in enumerate(frames):
        if k > 0:
            ref.run_gear(every, dt)
        worst = max(worst, float(np.abs(frame - ref.x).max()))
    assert worst <= 1e-10, worst
    np.testing.assert_allclose(peratom_compute(lmp, "xu", 3), ref.x, rtol=0, atol=1e-10)
    c = global_vector(lmp, "p")
    assert (c[0], c[1], c[2]) == (len(ref.bridges), ref.ruptured, ref.formed)
    assert ref.margin > 1e-8, "an event sits on a bridge threshold: the comparison is ill-posed"
    assert ref.formed >= 5 and ref.ruptured >= 3
    # the per-atom history is the reference's r_2..r_5
    assert ref.gear is not None
    hist = extract_history(lmp)
    expected = ref.gear.transpose(1, 0, 2).reshape(len(DISKS), 12)
    np.testing.assert_allclose(hist, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def read_frames(path: Path, natoms: int) -> list[np.ndarray]:
    """Positions (N, 3) of every frame of a ``dump custom id x y z`` file sorted by ID."""
    lines = path.read_text().splitlines()
    frames = []
    for k, line in enumerate(lines):
        if line.startswith("ITEM: ATOMS"):
            rows = [lines[k + 1 + j].split() for j in range(natoms)]
            frames.append(np.array([[float(v) for v in row[1:4]] for row in rows]))
    return frames


# ------------------------------------------------------------------ order test

SMOOTH_C = 100.0
"""Hardness of the smooth two-disk problem (exponent 1.5, Fc = 1, unit diameters)."""

DELTA_EQ = (1.0 / (0.5 * SMOOTH_C)) ** (2.0 / 3.0)
"""Equilibrium overlap: C_ij delta^1.5 = Fc with C_ij = C sqrt(R/2) = C/2."""

ORDER_DTS = (0.02, 0.01, 0.005, 0.0025)
"""Time steps of the order test (omega dt = 0.18 ... 0.022, omega ~ 9 / tau)."""

ORDER_TIME = 2.0
"""Duration of the order test, about three oscillations."""

STARTS = {
    "rest": (-1.5 * DELTA_EQ, 0.0),
    "moving": (-DELTA_EQ, 0.1),
}
"""Initial (gap, half relative speed) of the two disks.  ``rest``: at rest at a
turning point (zero jerk, so r_3 = 0 is exact at the start); ``moving``: at the
equilibrium overlap with relative speed 0.2 (jerk != 0).  Both oscillate with
overlaps between 0.033 and 0.11 (never separating: one bridge, no events)."""


def smooth_separation(tmp_path: Path, integrator: str, dt: float, start: str,
                      warm: int = 0) -> np.ndarray:
    """Centre distance of the two bridged disks every 0.1 tau over :data:`ORDER_TIME`.

    ``warm > 0``: the first step of length dt is made as ``warm`` steps of
    dt/warm, after which ``timestep dt`` rescales the derivatives (the
    warm-up recipe of docs/reference/fix_nve_gear.md).
    """
    gap, velocity = STARTS[start]
    workdir = tmp_path / f"{integrator.replace('/', '_')}_{start}_{dt:g}_{warm}"
    every, steps = round(0.1 / dt), round(ORDER_TIME / dt)
    stage = decks.pair_system(10.0, gap, 0.3, velocity=velocity, integrator=integrator,
                              timestep=dt, coeff=("*", "*", SMOOTH_C, 1.0, 0.05))
    if warm:
        stage += [f"timestep {dt / warm!r}", f"run {warm}", f"timestep {dt!r}",
                  "reset_timestep 1"]
    stage += [
        "compute cp all pair hertz/capillary",
        "variable sep equal x[2]-x[1]",
        "variable nb equal c_cp[1]",
        f'fix s all ave/time {every} 1 {every} v_sep v_nb file {workdir}/sep.txt format " %.17g"',
        f"run {steps - 1 if warm else steps}",
    ]
    decks.run([stage], workdir)
    table = np.loadtxt(workdir / "sep.txt")
    table = table[table[:, 0] > 0]  # t = 0.1, 0.2, ..., ORDER_TIME
    assert len(table) == round(ORDER_TIME / 0.1)
    assert np.all(table[:, 2] == 1), "the bridge must hold for the whole run"
    return table[:, 1]


def measured_order(tmp_path: Path, integrator: str, start: str,
                   warm: int = 0) -> tuple[list[float], float]:
    """Max trajectory error at each of :data:`ORDER_DTS` and the fitted order.

    The reference is ``nve/gear`` at dt = 0.02/64 with a warm-up of 64 steps
    (error below 1e-12: from rest ~1e-13; its start-up error, second order
    in dt/64/64, is ~1e-14).
    """
    ref = smooth_separation(tmp_path, GEAR, ORDER_DTS[0] / 64, start, warm=64)
    overlap = 1.0 - ref
    assert overlap.min() > 0.03, "the disks must stay overlapping (smooth force)"
    errors = [float(np.abs(smooth_separation(tmp_path, integrator, dt, start, warm) - ref).max())
              for dt in ORDER_DTS]
    order = float(np.polyfit(np.log(ORDER_DTS), np.log(errors), 1)[0])
    return errors, order


def test_order_of_accuracy(tmp_path: Path) -> None:
    """On a smooth problem the Gear scheme converges with order > 4; Verlet with 2.

    Two disks held together by one bridge (repulsion delta^1.5 against
    Fc = 1, overlapping at all times: no event, a smooth force) oscillate for
    three periods.  Error: largest deviation of their centre distance from
    the fine-dt reference, sampled every 0.1 tau; order: slope of log error
    against log dt over dt = 0.02 ... 0.0025 (measured 4.6 from rest, 2.0 for
    ``fix nve``).

    Started with a non-zero jerk, the start-up of the fix (r_3 = r_4 = r_5 = 0)
    makes an O(dt^3) error in r_3, i.e. O(dt^2) in the velocity, and the global
    error is second order again, though 7 x smaller than Verlet's at these dt
    (measured order 2.0).  This is asserted too, so that a better start-up shows
    up here (and in docs/reference/fix_nve_gear.md, where the numbers are).
    """
    table = {(integrator, start, 0): measured_order(tmp_path, integrator, start)
             for start in STARTS for integrator in (GEAR, "nve")}
    table[(GEAR, "moving", 64)] = measured_order(tmp_path, GEAR, "moving", warm=64)
    # the numbers of docs/reference/fix_nve_gear.md (shown with pytest -s)
    print("\nstart   integrator warm  " + "  ".join(f"dt={dt:<8g}" for dt in ORDER_DTS)
          + "  order")
    for (integrator, start, warm), (errors, order) in table.items():
        print(f"{start:<7} {integrator:<10} {warm:<4}  "
              + "  ".join(f"{e:<11.3e}" for e in errors) + f"  {order:.2f}")
    gear_errors, gear_order = table[(GEAR, "rest", 0)]
    verlet_errors, verlet_order = table[("nve", "rest", 0)]
    assert gear_order > 4.0, (gear_errors, gear_order)
    assert 1.8 < verlet_order < 2.2, (verlet_errors, verlet_order)
    assert all(g < 1e-2 * v for g, v in zip(gear_errors, verlet_errors, strict=True))
    moving_errors, moving_order = table[(GEAR, "moving", 0)]
    moving_verlet, _ = table[("nve", "moving", 0)]
    assert 1.8 < moving_order < 2.3, (moving_errors, moving_order)
    assert all(g < 0.5 * v for g, v in zip(moving_errors, moving_verlet, strict=True))
    warm_errors, _ = table[(GEAR, "moving", 64)]
    assert all(w < 0.02 * g for w, g in zip(warm_errors, moving_errors, strict=True))


# ---------------------------------------------------- history: restart, MPI, ...

HISTORY_DUMP = "hist"
"""Stem of the dump of the per-atom derivatives ``f_integrate[1..12]``."""


def history_snapshot(workdir: Path) -> decks.Stage:
    """Dump of the stored r_2..r_5 of every atom, sorted by ID."""
    return [
        f"write_dump all custom {workdir / HISTORY_DUMP}.dump id f_integrate[1*12] "
        "modify sort id format float %.17g",
    ]


def read_history(workdir: Path) -> np.ndarray:
    """The per-atom derivatives of :func:`history_snapshot`, (N, 12) in ID order."""
    return np.loadtxt(workdir / f"{HISTORY_DUMP}.dump", skiprows=9)[:, 1:]


def restart_stages(p: Shear, workdir: Path, half: int, restart: bool) -> list[decks.Stage]:
    """``run half`` twice, through a restart file or in one instance (same cut)."""
    first = decks.shear_deck(p) + decks.observe(workdir, "first") + decks.snapshot(
        workdir, "start") + [f"run {half}"]
    tail = [f"run {half}"] + decks.snapshot(workdir, "end") + history_snapshot(workdir)
    if not restart:
        return [first + ["unfix trace"] + decks.trace(workdir, "second") + tail]
    mid = workdir / "mid.restart"
    second = ([f"processors {p.processors}", f"read_restart {mid}"] + decks.shear_dynamics(p)
              + decks.observe(workdir, "second") + tail)
    return [first + [f"write_restart {mid}"], second]


@pytest.fixture(scope="module")
def gear_restart(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Output]:
    """Memoised ``restart_stages`` runs: ``gear_restart(nprocs, restart)``."""
    cache: dict[tuple[int, bool], Output] = {}

    def get(nprocs: int, restart: bool) -> Output:
        if (nprocs, restart) not in cache:
            workdir = tmp_path_factory.mktemp(f"gear_restart{nprocs}")
            p = Shear(integrator=GEAR, processors=ranks(nprocs))
            decks.run(restart_stages(p, workdir, NSTEPS // 2, restart), workdir, nprocs)
            cache[(nprocs, restart)] = load(workdir, traces=("first", "second"))
        return cache[(nprocs, restart)]

    return get


def assert_positions_close(actual: Output, expected: Output, atol: float, what: str) -> None:
    """Unwrapped positions and velocities at the end agree to ``atol`` (velocities relative)."""
    assert actual.end is not None and expected.end is not None
    np.testing.assert_array_equal(actual.end["id"], expected.end["id"])
    for name in ("xu", "yu"):
        np.testing.assert_allclose(actual.end[name], expected.end[name], rtol=0, atol=atol,
                                   err_msg=f"{what}: {name}")
    vmax = max(float(np.abs(expected.end[k]).max()) for k in ("vx", "vy"))
    for name in ("vx", "vy"):
        np.testing.assert_allclose(actual.end[name], expected.end[name], rtol=0,
                                   atol=atol * vmax, err_msg=f"{what}: {name}")


def test_restart_continues(gear_restart: Callable[..., Output]) -> None:
    """``write_restart`` / ``read_restart`` mid-run continues the Gear history.

    500 steps of the sheared cohesive system, ``write_restart``, a new instance
    reads it (the fix gets its r_2..r_5 and the time step of their scaling
    back from the file) and runs 500 more; the reference makes the same cut
    (two ``run 500`` in one instance: every run's setup applies the bridge
    rule at the corrected positions and, under shear, sees the box of the
    last step, see :func:`test_correctness.test_restart_mid_run`).  Counts
    must be equal exactly, positions, velocities and the stored derivatives
    to round-off (the restart file is read back in another atom order).
    """
    out, ref = gear_restart(1, True), gear_restart(1, False)
    assert_meaningful(ref)
    assert LOST_WARNING not in out.log
    assert_invariant(out.trace, "restarted")
    assert_same_run(out, ref, "restarted vs run + run")
    assert_positions_close(out, ref, ROUND_OFF, "restarted vs run + run")
    hist, ref_hist = read_history(out.workdir), read_history(ref.workdir)
    assert np.abs(ref_hist).max() > 0.0
    np.testing.assert_allclose(hist, ref_hist, rtol=0, atol=ROUND_OFF * np.abs(ref_hist).max())


@pytest.mark.mpi
def test_two_ranks_migration_and_restart(gear_restart: Callable[..., Output]) -> None:
    """Two ranks (``processors 2 1 1``), restart included, give the one-rank run.

    The disks stream along x across the subdomain boundary: at least 5 must
    change their owning rank, taking r_2..r_5 with them (``pack_exchange``);
    the restart file is written and read on 2 ranks.  Compared with the same
    stages on one rank, with the tolerances of :mod:`test_correctness`.
    """
    out, ref = gear_restart(2, True), gear_restart(1, True)
    assert out.start is not None and out.end is not None
    assert set(out.start["proc"]) == {0, 1}
    migrated = int(np.count_nonzero(out.start["proc"] != out.end["proc"]))
    assert migrated >= 5, f"only {migrated} atoms changed rank; the test needs migration"
    assert_invariant(out.trace, "2 ranks")
    assert_same_run(out, ref, "2 ranks vs 1 rank")
    hist, ref_hist = read_history(out.workdir), read_history(ref.workdir)
    np.testing.assert_allclose(hist, ref_hist, rtol=0, atol=POS_ATOL * np.abs(ref_hist).max())


Y_SPLIT_FLIPS = replace(FLIPPING, temperature=0.2, integrator=GEAR)
"""The flipping box of :func:`test_correctness.test_migration_one_vs_two_ranks`
(``y-split-flips``: erate 0.5, a flip every 58 steps, warm so that disks cross
the subdomain boundary along y) with ``fix nve/gear``."""


Y_SPLIT_STEPS = 400
"""Length of the runs of :func:`test_two_ranks_split_along_y_through_flips`: 7 flips.
Shorter than the 600 steps of the ``fix nve`` case because Gear's trajectory of
this system amplifies round-off faster: the relative difference of the pair
energy between 1 and 2 ranks grows smoothly (no jump at flips or rank changes)
from ~1e-15 at step 20 to ~1e-12 at step 400 and 6e-8 at step 600, where the
chaotic growth alone would exceed :data:`test_correctness.REL_TOL`."""

RANKS_EVERY = 10
"""Steps between the frames of the owning-rank dump of :func:`gear_y_split_run`."""


def gear_y_split_run(workdir: Path, nprocs: int) -> Output:
    """:data:`Y_SPLIT_STEPS` of :data:`Y_SPLIT_FLIPS` on ``nprocs`` ranks (``1 2 1`` on 2).

    With trace, start and end snapshots, the stored r_2..r_5 at the end and
    ``ranks.dump``: the owning rank of every atom every :data:`RANKS_EVERY`
    steps (a dump does not change the run).
    """
    p = replace(Y_SPLIT_FLIPS, processors="1 2 1" if nprocs == 2 else "* * 1")
    ranks_dump = [f"dump ranks all custom {RANKS_EVERY} {workdir / 'ranks.dump'} id proc",
                  "dump_modify ranks sort id"]
    stage = (decks.shear_deck(p) + decks.observe(workdir, "run") + decks.snapshot(workdir, "start")
             + ranks_dump + [f"run {Y_SPLIT_STEPS}", "undump ranks"]
             + decks.snapshot(workdir, "end") + history_snapshot(workdir))
    decks.run([stage], workdir, nprocs)
    return load(workdir, erate=p.erate)


def rank_changes(workdir: Path) -> int:
    """Number of times an atom changed its owning rank between frames of ``ranks.dump``."""
    lines = (workdir / "ranks.dump").read_text().splitlines()
    natoms = int(lines[3])
    rows = [line for k, line in enumerate(lines) if k % (natoms + 9) >= 9]
    table = np.loadtxt(rows, dtype=np.int64).reshape(-1, natoms, 2)
    assert np.all(table[:, :, 0] == table[0, :, 0])
    return int(np.count_nonzero(np.diff(table[:, :, 1], axis=0)))


@pytest.mark.mpi
def test_two_ranks_split_along_y_through_flips(tmp_path: Path) -> None:
    """Two ranks split along y (``processors 1 2 1``), through box flips, give the one-rank run.

    The split is across the shear gradient: disks change rank by their
    thermal motion and through the Lees-Edwards boundary (wrapped by the
    tilted box vector, v_x shifted by erate * L_y), ghosts across the split
    come from the sheared periodic image, and at every flip ``fix
    flip/remap`` re-wraps atoms that may then belong to the other rank.  In
    each of these the r_2..r_5 of an atom must travel with it.  Checked:

    * the grid is split along y: at the start (tilt 0) rank 0 owns exactly
      the disks in the lower half of the box;
    * at least 3 flips (``xy`` dropped and changed sign, as in
      :func:`test_correctness.test_bridges_survive_box_flips`) and at least 10
      changes of an atom's owning rank, sampled every :data:`RANKS_EVERY` steps
      (the rank at the end alone undercounts: disks cross back and forth);
    * counts equal exactly at every step, trace, positions and velocities
      relative to the shear flow to the tolerances of :mod:`test_correctness`
      (:func:`assert_same_run`), and the stored derivatives to
      :data:`POS_ATOL` of their largest magnitude, as in
      :func:`test_two_ranks_migration_and_restart`.

    Fails when the one-rank reference drops its Gear history mid-run (``unfix``
    and a new ``fix nve/gear`` at step 200, which restarts r_2..r_5 from the
    forces as a history lost on migration would: bridge counts differ from
    step 229 on, end positions by 0.17), checked, and when it is run with
    ``fix nve`` (counts differ from step 50), checked.
    """
    ref = gear_y_split_run(tmp_path / "one", 1)
    out = gear_y_split_run(tmp_path / "two", 2)
    assert out.start is not None and out.end is not None
    box = decks.read_box(tmp_path / "two" / "start.box")
    lower = out.start["y"] < box.lo[1] + 0.5 * box.ly
    np.testing.assert_array_equal(out.start["proc"], np.where(lower, 0, 1),
                                  "processors 1 2 1 does not split along y")
    flips = flip_steps(out.trace)
    assert flips.size >= 3, f"only {flips.size} flips"
    assert np.all(out.trace["xy"][flips - 1] > 0.0) and np.all(out.trace["xy"][flips] < 0.0)
    migrations = rank_changes(out.workdir)
    assert migrations >= 10, f"only {migrations} rank changes; the test needs migration"
    assert out.trace["ruptured"][-1] - out.trace["ruptured"][0] >= 20
    assert LOST_WARNING not in out.log
    assert_invariant(out.trace, "2 ranks (1 2 1), Gear")
    assert_same_run(out, ref, "2 ranks (1 2 1) vs 1 rank, Gear")
    hist, ref_hist = read_history(out.workdir), read_history(ref.workdir)
    assert np.abs(ref_hist).max() > 0.0
    np.testing.assert_allclose(hist, ref_hist, rtol=0, atol=POS_ATOL * np.abs(ref_hist).max())


def run_shear(workdir: Path, p: Shear, runs: Sequence[int] = (NSTEPS,)) -> Output:
    """One sheared run on one rank, with trace and start and end snapshots.

    Also writes ``local.ids``: the atom IDs in local (storage) order at the end.
    """
    local = f"write_dump all custom {workdir / 'local.ids'} id"
    decks.run([shear_stage(p, workdir, runs) + [local]], workdir)
    return load(workdir)


def local_order(workdir: Path) -> np.ndarray:
    """Atom IDs in local storage order at the end of :func:`run_shear`."""
    return np.loadtxt(workdir / "local.ids", skiprows=9, dtype=np.int64)


def test_sorting_keeps_history(tmp_path: Path) -> None:
    """Sorting every 10 steps (``atom_modify sort 10 0.5``) equals no sorting.

    Sorting permutes the local atoms (``copy_arrays``); a history left behind
    would give the atoms wrong derivatives at once.  Counts exact, positions
    and velocities to round-off: the pair sums run in another order.  With
    ``newton on`` (the default of :class:`Shear`) the style's newton-on list
    also sums the forces on ghost images apart and adds them to the owners
    by reverse comm, which changes the order more between atom orders:
    measured 1.8e-11 in positions and 9.0e-11 in velocities (relative to
    the largest), against 6e-12 and 3.9e-11 with ``newton off`` or before
    the newton-on list; hence 3 x :data:`ROUND_OFF`.  A lost history
    changes positions by > 1e-6 within a few steps.
    """
    p = Shear(integrator=GEAR)
    sorted_run = run_shear(tmp_path / "sorted", replace(p, sort="10 0.5"))
    unsorted = run_shear(tmp_path / "unsorted", replace(p, sort="0 0"))
    assert_meaningful(unsorted)
    ids = np.sort(local_order(tmp_path / "unsorted"))
    assert np.array_equal(local_order(tmp_path / "unsorted"), ids)
    assert not np.array_equal(local_order(tmp_path / "sorted"), ids), "no sorting happened"
    assert_invariant(sorted_run.trace, "sorted")
    assert_same_run(sorted_run, unsorted, "sort 10 vs no sort")
    assert_positions_close(sorted_run, unsorted, 3 * ROUND_OFF, "sort 10 vs no sort")


def y_wraps(out: Output, workdir: Path) -> int:
    """Number of atoms whose periodic image along y changed between start and end."""
    assert out.start is not None and out.end is not None
    box = decks.read_box(workdir / "end.box")
    return int(np.count_nonzero(np.round((out.end["yu"] - out.end["y"]) / box.ly)
                                != np.round((out.start["yu"] - out.start["y"]) / box.ly)))


def test_flips_and_lees_edwards_wraps(tmp_path: Path) -> None:
    """Box flips and wraps through y with the ``remap v`` velocity shift keep the history.

    The tall, narrow box of :func:`test_correctness.test_bridges_survive_box_flips`
    at erate 0.5, warm (T = 0.3) so that disks cross the y boundary.
    ``Domain::pbc()`` wraps such a disk by the tilted box vector and shifts
    its v_x by the box velocity erate * ly (~12 here) when the neighbor list
    is rebuilt, after the predictor and before the forces, as ``fix
    flip/remap`` does at flip steps (see
    :func:`test_flip_remap_wraps_reach_the_history`).  Since the fix takes
    r_1 = v dt from ``atom->v``, the shift lands on the first derivative and
    the higher ones (accelerations) are unchanged, as they should be.  Checked:

    * at least 3 flips and 3 disks wrapped through y;
    * the same run with ``flip no``, and with skin 0.05 instead of 0.5
      (wraps at other steps: 299 instead of ~165 list builds), is the same
      to round-off;
    * the flow temperature (``compute temp/deform``) changes by less than 5 %
      per step: a wrap whose shift missed the integrator state would leave
      one disk ~12 too fast and raise T by ~100 %.
    """
    p = Shear(erate=0.5, nx=6, ny=12, temperature=0.3, skin=0.5, integrator=GEAR)
    out = run_shear(tmp_path / "flip", p, runs=(300,))
    tr = out.trace
    assert flip_steps(tr).size >= 3
    assert y_wraps(out, tmp_path / "flip") >= 3
    temp = tr["temp"]
    assert float(np.abs(np.diff(temp)).max()) < 0.05 * float(temp.min())
    assert LOST_WARNING not in out.log
    assert_invariant(tr, "flip yes")
    for label, q in (("flip no", replace(p, flip=False)), ("skin 0.05", replace(p, skin=0.05))):
        other = run_shear(tmp_path / label.replace(" ", "_"), q, runs=(300,))
        assert_invariant(other.trace, label)
        assert_same_run(out, other, f"flip yes vs {label}", skip=("xy",))
    builds = neighbor_builds(load(tmp_path / "skin_0.05").log)
    assert builds > 1.5 * neighbor_builds(out.log)


@pytest.mark.parametrize("correction", [True, False], ids=["corrected", "plain-lammps"])
def test_flip_remap_wraps_reach_the_history(tmp_path: Path, correction: bool) -> None:
    """The velocity shifts of ``fix flip/remap`` at flip steps land on Gear's r_1.

    The dilute sheared gas of :func:`test_flip.test_velocities_continuous_across_flips`
    (400 wet disks, ``hertz/capillary``, skin 3 D, five flips) with
    ``fix nve/gear``.  At a flip step ``fix flip/remap`` (made by the pair
    style) wraps the atoms outside the box through y in ``post_integrate``,
    after the predictor, and shifts their v_x by erate * L_y = 20; the
    corrector takes r_1 = v dt from ``atom->v``, so the shift must carry
    into the next steps: every velocity relative to the shear flow stays
    continuous across every flip (largest change < 6, against 20 for a lost
    shift), the flow temperature changes by less than 1 %, and at least 3
    atoms were wrapped by the fix (the case is reached).  Positive control:
    with ``flip_remap no`` (plain LAMMPS, shifts lost) jumps of ~20 are seen.
    """
    out = run_gas(Gas(pair="hertz/capillary", correction=correction, integrator=GEAR),
                  tmp_path)
    assert_continuous_across_flips(out, correction)


# ----------------------------------------------------------- time step, 2D, errors


def extract_history(lmp: Any) -> np.ndarray:
    """``f_integrate[1..12]`` (N, 12) in atom-ID order; asserts column 13 (started) is 1."""
    table = by_id(lmp, np.asarray(lmp.numpy.extract_fix("integrate", LMP_STYLE_ATOM,
                                                        LMP_TYPE_ARRAY)))
    assert table.shape[1] == 13 and np.all(table[:, 12] == 1.0)
    return table[:, :12]


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_timestep_change_rescales_history(make_lmp: MakeLmp, tmp_path: Path,
                                          factor: float) -> None:
    """``timestep`` between runs rescales r_k by q^k; the smooth problem stays accurate.

    The two bridged disks of the order test, from rest: ``run`` at dt = 0.005,
    ``timestep q dt``, and the stored r_2 .. r_5 must be multiplied by q^2 ..
    q^5 (exactly: q is a power of 2).  Continuing for the same time,
    the centre distance must still agree with the fine reference to 1e-7
    (measured: ~1e-9; without the rescaling r_2 would be off by the factor
    q^2, an acceleration error of order one).
    """
    gap, velocity = STARTS["rest"]
    dt, half = 0.005, 1.0
    lmp = make_lmp(log=str(tmp_path / "log.lammps"))
    lmp.commands_list(decks.pair_system(10.0, gap, 0.3, velocity=velocity, integrator=GEAR,
                                        timestep=dt, coeff=("*", "*", SMOOTH_C, 1.0, 0.05)))
    lmp.command(f"run {round(half / dt)}")
    before = extract_history(lmp)
    lmp.command(f"timestep {factor * dt!r}")
    after = extract_history(lmp)
    powers = np.repeat(np.arange(2, 6), 3)
    np.testing.assert_array_equal(after, before * factor**powers)
    lmp.command(f"run {round(half / (factor * dt))}")
    x = atom_array(lmp, "x")
    sep = float(x[1, 0] - x[0, 0])
    ref = smooth_separation(tmp_path, GEAR, 0.02 / 64, "rest", warm=64)
    # the reference samples t = 0.1, 0.2, ...: index 19 is t = 2 * half
    assert abs(sep - ref[round(2 * half / 0.1) - 1]) < 1e-7


def test_timestep_change_after_read_restart(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """A new time step set between ``read_restart`` and the first run rescales r_k.

    LAMMPS calls no ``reset_dt()`` before the first run of an instance; the fix
    keeps the time step of its derivatives in the restart file and rescales at
    setup.  Restored with the same time step they must equal the written ones
    exactly; with twice the time step, 2^k times them.
    """
    gap, velocity = STARTS["moving"]
    restart = tmp_path / "pair.restart"
    first = make_lmp()
    first.commands_list(decks.pair_system(10.0, gap, 0.3, velocity=velocity, integrator=GEAR,
                                          timestep=0.005, coeff=("*", "*", SMOOTH_C, 1.0, 0.05)))
    first.commands_list(["run 100", f"write_restart {restart}"])
    written = extract_history(first)
    assert np.abs(written[:, 3:]).max() > 0.0  # r_3..r_5 have grown from 0
    powers = np.repeat(np.arange(2, 6), 3)
    for factor in (1.0, 2.0):
        lmp = make_lmp()
        lmp.commands_list([f"read_restart {restart}", "fix integrate all nve/gear",
                           "fix 2d all enforce2d", f"timestep {0.005 * factor!r}", "run 0"])
        np.testing.assert_array_equal(extract_history(lmp), written * factor**powers)


def test_new_atoms_start_from_forces(make_lmp: MakeLmp) -> None:
    """An atom created between runs starts from its force; the others continue.

    After 50 steps of the moving two-disk pair, ``create_atoms`` adds a disk
    overlapping disk 2.  At the setup of the next run the new disk gets
    r_2 = dt^2/2 f/m (from the setup forces) and r_3 = r_4 = r_5 = 0, and
    column 13 (started) becomes 1; disks 1 and 2 keep their derivatives.
    """
    gap, velocity = STARTS["moving"]
    dt = 0.005
    lmp = make_lmp()
    lmp.commands_list(decks.pair_system(10.0, gap, 0.3, velocity=velocity, integrator=GEAR,
                                        timestep=dt, coeff=("*", "*", SMOOTH_C, 1.0, 0.05)))
    lmp.command("run 50")
    before = extract_history(lmp)
    x2 = atom_array(lmp, "x")[1]
    lmp.commands_list([f"create_atoms 1 single {x2[0]:.17g} {x2[1] + 0.98:.17g} 0.0",
                       "set atom 3 diameter 1.0", "set atom 3 density 1.0", "run 0"])
    table = by_id(lmp, np.asarray(lmp.numpy.extract_fix("integrate", LMP_STYLE_ATOM,
                                                        LMP_TYPE_ARRAY)))
    assert table.shape == (3, 13) and np.all(table[:, 12] == 1.0)
    np.testing.assert_array_equal(table[:2, :12], before)
    force, mass = atom_array(lmp, "f")[2], atom_array(lmp, "rmass")[2]
    assert abs(force[1]) > 0.1  # in contact (and bridged) with disk 2
    np.testing.assert_allclose(table[2, :3], 0.5 * dt * dt * force / mass, rtol=1e-15, atol=0)
    assert np.all(table[2, 3:12] == 0.0)


def test_enforce2d(make_lmp: MakeLmp) -> None:
    """``fix enforce2d`` keeps Gear's z motion exactly zero under a z force.

    A force along z (``fix addforce``, before ``enforce2d``, whose
    ``post_force`` then zeroes f_z and v_z before the corrector) must leave
    z, v_z and the stored z derivatives exactly 0 while x, y move; without
    ``enforce2d`` the same force lifts the disks by ~F t^2 / 2m.
    """
    base = decks.pair_system(10.0, -0.01, 0.3, velocity=0.05, integrator=GEAR)
    base = [c for c in base if not c.startswith("fix 2d")]
    for enforce in (True, False):
        lmp = make_lmp()
        lmp.commands_list(base + ["fix lift all addforce 0.0 0.0 0.1"]
                          + (["fix 2d all enforce2d"] if enforce else []) + ["run 200"])
        x = np.asarray(lmp.numpy.extract_atom("x"))[:2]
        v = np.asarray(lmp.numpy.extract_atom("v"))[:2]
        hist = extract_history(lmp)
        if enforce:
            assert np.all(x[:, 2] == 0.0) and np.all(v[:, 2] == 0.0)
            assert np.all(hist[:, 2::3] == 0.0)
            assert np.abs(x[1, 0] - x[0, 0] - 1.0 + 0.01) > 1e-3  # the disks did move
        else:
            assert np.all(x[:, 2] > 1e-3)


def planar_runs(tmp_path: Path, lift: str = "") -> dict[str, tuple[Output, np.ndarray]]:
    """The sheared Gear system under one ``enforce2d`` and under two (odd, even atoms).

    ``lift`` adds a z force (``fix addforce``): ``"early"`` before the integrator
    and ``enforce2d``, ``"late"`` after ``enforce2d`` (which then no longer zeroes
    f_z before the corrector).  Returns ``{"planar" | "split": (output, [id, z, vz]
    at the end)}``.
    """
    p = Shear(integrator=GEAR)
    one = "fix 2d all enforce2d"
    split = ["group odd id 1:100000:2", "group even subtract all odd",
             "fix 2da odd enforce2d", "fix 2db even enforce2d"]
    runs = {}
    for name, lines in (("planar", [one]), ("split", split)):
        workdir = tmp_path / f"{name}_{lift or 'plain'}"
        stage = shear_stage(p, workdir, (NSTEPS,))
        assert stage.count(one) == 1
        at = stage.index(one)
        force = ["fix lift all addforce 0.0 0.0 0.1"]
        stage = stage[:at] + lines + (force if lift == "late" else []) + stage[at + 1:]
        if lift == "early":
            integrate = next(k for k, line in enumerate(stage) if line.startswith("fix integrate"))
            stage[integrate:integrate] = force
        stage.append(f"write_dump all custom {workdir / 'z.dump'} id z vz "
                     "modify sort id format float %.17g")
        decks.run([stage], workdir)
        runs[name] = (load(workdir), np.loadtxt(workdir / "z.dump", skiprows=9))
    return runs


def test_planar_skip_is_exact(tmp_path: Path) -> None:
    """In 2D under one ``enforce2d`` on the whole group, z is not integrated: same bits.

    ``fix nve/gear`` skips z when a ``fix enforce2d`` covers every atom of its
    group (f_z and v_z are zero before every corrector).  Two ``enforce2d``
    fixes on the odd and the even atoms do the same physics, but neither
    covers the group, so z is integrated, with its zeros.  The sheared wet
    system (bridges, flips) must give the same trace and end state to the
    last bit.

    Which path ran shows in z: with a z force (``fix addforce`` before the
    integrator and ``enforce2d``) in the forces when the integrator starts its
    atoms (r_2 = dt^2/2 f/m), the integrated z moves in the first predictor;
    skipped, it stays 0.  A z force added after ``enforce2d`` reaches the
    corrector, so there z is integrated under one ``enforce2d`` too.
    """
    plain = planar_runs(tmp_path)
    (planar, planar_z), (split, split_z) = plain["planar"], plain["split"]
    assert_meaningful(planar)
    for column, values in planar.trace.items():
        np.testing.assert_array_equal(values, split.trace[column], column)
    assert planar.end is not None and split.end is not None
    for column, values in planar.end.items():
        np.testing.assert_array_equal(values, split.end[column], column)
    np.testing.assert_array_equal(planar_z, split_z, "z, vz")

    lifted = planar_runs(tmp_path, lift="early")
    assert np.all(lifted["planar"][1][:, 1] == 0.0), "z moved: fix nve/gear integrated z"
    assert np.any(lifted["split"][1][:, 1] != 0.0), "z did not move: z was not integrated"

    # a post_force fix after enforce2d: f_z is not zero at the corrector, so z
    # is integrated (as fix nve does) under one enforce2d too
    late = planar_runs(tmp_path, lift="late")
    assert np.any(late["planar"][1][:, 1] != 0.0), "z force after enforce2d ignored"


ERRORS = [
    pytest.param(["run_style respa 2 2"],
                 r"Fix integrate \(nve/gear\) does not support run_style respa.*"
                 r"use 'run_style verlet'", id="respa"),
    pytest.param(["fix other all nve"],
                 r"Fix integrate \(nve/gear\): 2 atom\(s\) of group all are also integrated by "
                 r"fix other \(nve, group all\).*'unfix other' or use disjoint groups",
                 id="nve-same-group"),
    pytest.param(["group one id 1", "fix other one nve"],
                 r"1 atom\(s\) of group all are also integrated by fix other \(nve, group one\)",
                 id="nve-overlapping-group"),
    pytest.param(["fix second all nve/gear"],
                 r"also integrated by fix (second|integrate) \(nve/gear", id="two-gears"),
    pytest.param(["fix bad all nve/gear 0.001"],
                 r"Fix nve/gear: unknown argument '0.001'; usage: 'fix ID group nve/gear "
                 r"\[reset_at_events yes\|no\]'", id="extra-argument"),
    pytest.param(["unfix integrate", "fix bad all nve/gear reset_at_events"],
                 r"keyword 'reset_at_events' needs a value, yes or no", id="reset-no-value"),
    pytest.param(["unfix integrate", "fix bad all nve/gear reset_at_events maybe"],
                 r"Expected boolean parameter instead of 'maybe'", id="reset-not-boolean"),
    pytest.param(["pair_style zero 2.0", "pair_coeff * *", "unfix integrate",
                  "fix bad all nve/gear reset_at_events yes"],
                 r"Fix bad \(nve/gear\) reset_at_events yes needs pair_style hertz/capillary.*"
                 r"got pair style zero", id="reset-other-pair-style"),
]


@pytest.mark.parametrize(("commands", "message"), ERRORS)
def test_errors(make_lmp: MakeLmp, commands: list[str], message: str) -> None:
    """rRESPA, a second integrator on the same atoms and extra arguments stop with an error.

    Run in this process: a crash instead of an error would kill pytest.
    """
    lmp = make_lmp()
    lmp.commands_list(decks.pair_system(10.0, -0.01, 0.3, integrator=GEAR))
    with pytest.raises(Exception, match=message):
        lmp.commands_list([*commands, "run 0"])


def test_disjoint_groups_with_nve(make_lmp: MakeLmp) -> None:
    """``nve/gear`` on one group and ``nve`` on a disjoint one is allowed and runs."""
    lmp = make_lmp()
    lmp.commands_list(decks.pair_system(10.0, -0.01, 0.3, integrator=GEAR, velocity=0.05))
    lmp.commands_list(["unfix integrate", "group one id 1", "group two id 2",
                       "fix a one nve/gear", "fix b two nve", "run 100"])
    x = np.asarray(lmp.numpy.extract_atom("x"))[:2, 0]
    assert abs(abs(x[1] - x[0]) - 0.99) > 1e-4



# ------------------------------------------------------------ reset at events


def collide_across_boundary(make_lmp: MakeLmp, newton: str, reset: str,
                            steps: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Two disks meet head-on across the periodic boundary, form a bridge, rebound and
    break it; per step: bridges, r_3..r_5 of both disks (2, 9) and positions (2, 3)."""
    lmp = make_lmp()
    lmp.command(f"newton {newton}")
    lmp.commands_list(decks.pair_system(10.0, 0.02, 0.3, velocity=-0.25, at=8.5,
                                        timestep=2e-3, coeff=("*", "*", 100.0, 1.0, 0.01),
                                        integrator=f"{GEAR} reset_at_events {reset}"))
    lmp.commands_list(["displace_atoms all move 0.7 0 0", "compute b all pair hertz/capillary",
                       "thermo_style custom step pe c_b[1]", "thermo_modify norm no",
                       "thermo 1", "run 0"])
    rows = []
    for _ in range(steps):
        lmp.command("run 1 pre no post no")
        rows.append((float(global_vector(lmp, "b")[0]), extract_history(lmp)[:, 3:].copy(),
                     atom_array(lmp, "x").copy()))
    return rows


@pytest.mark.parametrize("newton", ["off", "on"])
def test_reset_at_events(make_lmp: MakeLmp, newton: str) -> None:
    """``reset_at_events yes``: r_3..r_5 of both disks are zero after the step of a bridge
    formation and of a rupture, and only there; before the first event the trajectory
    is the one without the option.

    The disks meet across the periodic boundary, so each sees the other as a ghost
    image; the result must not depend on the newton setting.
    """
    runs = {reset: collide_across_boundary(make_lmp, newton, reset, 500)
            for reset in ("no", "yes")}
    bridges = np.array([row[0] for row in runs["yes"]])
    changes = np.flatnonzero(np.diff(np.concatenate([[0.0], bridges])))
    assert list(bridges[changes]) == [1.0, 0.0], "expected one formation, then one rupture"
    formed, ruptured = changes
    for k in (formed, ruptured):
        assert np.all(runs["yes"][k][1] == 0.0), f"r_3..r_5 not reset at step {k + 1}"
        assert np.all(np.abs(runs["no"][k][1]).max(axis=1) > 0.0)
    # in contact the derivatives build up again; after the rupture (free flight) the
    # reset ones stay exactly zero, the others carry the old force law along
    assert np.all(np.abs(runs["yes"][formed + 1][1]).max(axis=1) > 0.0)
    assert np.all(runs["yes"][ruptured + 1][1] == 0.0)
    assert np.all(np.abs(runs["no"][ruptured + 1][1]).max(axis=1) > 0.0)
    in_contact = [k for k in range(formed + 1, ruptured)]
    assert all(np.abs(runs["yes"][k][1]).max() > 0.0 for k in in_contact)
    for k in range(formed + 1):
        np.testing.assert_array_equal(runs["yes"][k][2], runs["no"][k][2])
    assert np.abs(runs["yes"][ruptured][2] - runs["no"][ruptured][2]).max() > 0.0

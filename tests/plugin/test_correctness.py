"""Correctness of pair style ``hertz/capillary`` in real LAMMPS runs.

Every test runs the real plugin in real LAMMPS (in this process, or under
``mpiexec`` in a subprocess for the ``mpi`` tests) and checks, besides its
own subject, the bookkeeping invariant ``c_ID[1] == c_ID[3] - c_ID[2]``
(bridges now = formed - ruptured) exactly at every time step.

Tolerances.  Two runs that do the same physics in a different order
(neighbor lists of another skin, other MPI decompositions, a restart, ...)
differ by floating-point round-off, which the chaotic dynamics amplifies;
over the runs used here (<= 1000 steps) the observed differences are below
1e-9 (positions 4e-10 and velocities 9e-10 between 1 and 2 ranks split
along y at temperature 0.2, at most 1e-10 otherwise).  Hence:

* bridge counts (now, formed, ruptured) and step numbers must be equal exactly,
* unwrapped positions must agree to :data:`POS_ATOL` = 1e-8 (disk diameter 1),
* velocities relative to the shear flow to :data:`VEL_ATOL` = 1e-8,
* other trace quantities (pair energy, dissipated energy, virial, flow
  temperature, tilt) must agree to :data:`REL_TOL` = 1e-8 relative to the
  largest magnitude of that quantity in the run.

A single bridge formed or ruptured differently changes the pair energy by
about ``Fc * s_c = 0.05`` and the positions by far more than 1e-8 within a
few steps, so these tolerances separate round-off from real differences by
many orders of magnitude.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import correctness_decks as decks
from correctness_decks import Shear

NSTEPS = 1000
"""Length of the reference shear run (10 time units at dt = 0.01, strain 1)."""

POS_ATOL = 1e-8
"""Absolute tolerance of unwrapped positions between equivalent runs."""

VEL_ATOL = 1e-8
"""Absolute tolerance of velocities relative to the shear flow (thermal speed ~0.1-0.5)."""

REL_TOL = 1e-8
"""Tolerance of continuous trace quantities, relative to their largest magnitude."""

COUNTS = ("bridges", "ruptured", "formed")
"""Trace columns that must agree exactly."""

CONTINUOUS = ("epair", "dissipated", "xy", "temp", "pxx", "pyy", "pxy")
"""Trace columns that must agree to round-off."""

LOST_WARNING = "lost their partner atom"
"""Part of the plugin's warning about bridges whose partner atom no longer exists
(:func:`test_deleted_partner_is_reported` shows that it is printed to the log)."""

TWO_RANKS = pytest.param(2, marks=pytest.mark.mpi, id="2ranks")
ONE_RANK = pytest.param(1, id="1rank")

Trace = dict[str, NDArray[np.float64]]
Atoms = dict[str, NDArray[np.float64]]


# ---------------------------------------------------------------------- helpers


@dataclass(frozen=True)
class Output:
    """Files of one run, read back.

    Parameters
    ----------
    trace
        Per-step trace (all trace files of the run, concatenated).
    start, end
        Atoms at the start and at the end (``None`` if not dumped).
    log
        Text of all LAMMPS logs of the run.
    workdir
        Directory of the run.
    erate
        Shear rate of ``fix deform`` (0 without shear): sets the streaming
        velocity that :func:`peculiar_velocities` subtracts.
    """

    trace: Trace
    start: Atoms | None
    end: Atoms | None
    log: str
    workdir: Path
    erate: float = 0.0


def load(workdir: Path, traces: Sequence[str] = ("run",), erate: float = 0.0) -> Output:
    """Read the trace files ``traces``, ``start.dump``, ``end.dump`` and logs of a run."""

    def dump(name: str) -> Atoms | None:
        path = workdir / f"{name}.dump"
        return decks.read_dump(path) if path.exists() else None

    logs = "".join(p.read_text() for p in sorted(workdir.glob("log*.lammps")))
    trace = decks.read_trace(*(workdir / f"{t}.trace" for t in traces))
    return Output(trace, dump("start"), dump("end"), logs, workdir, erate)


def shear_stage(p: Shear, workdir: Path, runs: Sequence[int]) -> decks.Stage:
    """Sheared system with trace, start and end snapshots and the given ``run`` commands."""
    return (
        decks.shear_deck(p)
        + decks.observe(workdir, "run")
        + decks.snapshot(workdir, "start")
        + [f"run {n}" for n in runs]
        + decks.snapshot(workdir, "end")
    )


@pytest.fixture(scope="module")
def shear(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Output]:
    """Memoised sheared-system runs, shared by the tests of this module.

    Returns
    -------
    Callable
        ``shear(p, nprocs=1, runs=(NSTEPS,))`` runs :class:`Shear` ``p`` on
        ``nprocs`` ranks with one ``run`` command per entry of ``runs`` and
        returns its :class:`Output`.
    """
    cache: dict[tuple[Shear, int, tuple[int, ...]], Output] = {}

    def get(p: Shear, nprocs: int = 1, runs: Sequence[int] = (NSTEPS,)) -> Output:
        key = (p, nprocs, tuple(runs))
        if key not in cache:
            workdir = tmp_path_factory.mktemp("shear")
            decks.run([shear_stage(p, workdir, runs)], workdir, nprocs)
            cache[key] = load(workdir, erate=p.erate)
        return cache[key]

    return get


def ranks(nprocs: int) -> str:
    """``processors`` argument: a 2 x 1 grid on 2 ranks (split along the flow)."""
    return "2 1 1" if nprocs == 2 else "* * 1"


def assert_invariant(trace: Trace, what: str = "") -> None:
    """Assert ``bridges == formed - ruptured`` exactly at every step, with integer counts."""
    nb, nf, nr = trace["bridges"], trace["formed"], trace["ruptured"]
    bad = np.flatnonzero(nb != nf - nr)
    assert bad.size == 0, (
        f"{what}: c_ID[1] != c_ID[3] - c_ID[2] at {bad.size} steps, first at step "
        f"{int(trace['step'][bad[0]])}: bridges {nb[bad[0]]}, formed {nf[bad[0]]}, "
        f"ruptured {nr[bad[0]]}"
        if bad.size
        else ""
    )
    for name in COUNTS:
        assert np.all(trace[name] == np.round(trace[name])), f"{what}: {name} not integer"
    assert np.all(nb >= 0), f"{what}: negative bridge count"
    assert np.all(np.diff(nf) >= 0) and np.all(np.diff(nr) >= 0), f"{what}: counter decreased"


def assert_same_run(actual: Output, expected: Output, what: str, skip: Sequence[str] = ()) -> None:
    """Assert that two runs of the same physics agree (counts exactly, the rest to round-off).

    Parameters
    ----------
    actual, expected
        The runs.
    what
        Label for failure messages.
    skip
        Trace columns not to compare.
    """
    np.testing.assert_array_equal(actual.trace["step"], expected.trace["step"], f"{what}: steps")
    for name in COUNTS:
        a, e = actual.trace[name], expected.trace[name]
        bad = np.flatnonzero(a != e)
        assert bad.size == 0, (
            f"{what}: {name} differ at {bad.size} steps, first at step "
            f"{int(expected.trace['step'][bad[0]])}: {a[bad[0]]} vs {e[bad[0]]}; "
            f"final {a[-1]} vs {e[-1]}"
            if bad.size
            else ""
        )
    for name in CONTINUOUS:
        if name in skip:
            continue
        e = expected.trace[name]
        atol = REL_TOL * max(float(np.max(np.abs(e))), 1e-300)
        np.testing.assert_allclose(
            actual.trace[name], e, rtol=0, atol=atol, err_msg=f"{what}: {name}"
        )
    assert actual.end is not None and expected.end is not None
    np.testing.assert_array_equal(actual.end["id"], expected.end["id"])
    for name in ("xu", "yu"):
        np.testing.assert_allclose(
            actual.end[name], expected.end[name], rtol=0, atol=POS_ATOL, err_msg=f"{what}: {name}"
        )
    assert actual.erate == expected.erate, f"{what}: different shear rates"
    np.testing.assert_allclose(
        peculiar_velocities(actual), peculiar_velocities(expected), rtol=0, atol=VEL_ATOL,
        err_msg=f"{what}: velocities relative to the shear flow",
    )


def peculiar_velocities(out: Output) -> NDArray[np.float64]:
    """Velocities at the end relative to the streaming profile, shape (N, 2).

    ``remap v`` changes vx by the box's tilt rate erate * ly whenever an atom
    is wrapped across y, which happens only at neighbor-list builds, i.e. at
    different steps in runs with different skins.  vx - erate y, with the
    wrapped y, is the same whether or not an atom has been wrapped yet (up to
    the constant erate ylo, the same in the runs compared).
    """
    assert out.end is not None
    vx = out.end["vx"] - out.erate * out.end["y"]
    return np.column_stack([vx, out.end["vy"]])


def assert_meaningful(out: Output) -> None:
    """The reference shear run has many bridges and many formation and rupture events."""
    tr = out.trace
    assert tr["bridges"].min() >= 100, "too few bridges for a meaningful test"
    assert tr["formed"][-1] - tr["formed"][0] >= 100, "too few bridges formed during the run"
    assert tr["ruptured"][-1] >= 100, "too few ruptures during the run"


def touching(atoms: Atoms, box_file: Path) -> int:
    """Number of pairs in contact (``s <= 0``, nearest image) in a snapshot."""
    return int(np.count_nonzero(decks.separations(atoms, decks.read_box(box_file)) <= 0.0))


def neighbor_builds(log: str) -> int:
    """Number of neighbor list builds reported in a LAMMPS log (summed over runs)."""
    return sum(int(n) for n in re.findall(r"^Neighbor list builds = (\d+)", log, re.MULTILINE))


def total_neighbors(log: str) -> int:
    """``Total # of neighbors`` of the first run in a LAMMPS log (all ranks)."""
    match = re.search(r"^Total # of neighbors = (\d+)", log, re.MULTILINE)
    assert match, "no neighbor count in the log"
    return int(match.group(1))


def flip_steps(trace: Trace) -> NDArray[np.int64]:
    """Trace indices of the steps at which ``fix deform`` flipped the tilt (xy dropped)."""
    return np.flatnonzero(np.diff(trace["xy"]) < 0.0) + 1


# ------------------------------------------------------------------------ tests


@pytest.mark.parametrize("skin", [0.05, 0.001])
def test_bridges_exact_across_neighbor_rebuilds(shear: Callable[..., Output], skin: float) -> None:
    """1. Same bridges, events and positions at any skin, down to skin << s_c.

    The sheared, cohesive bidisperse system (168 disks, 124-328 bridges, 375
    formations and 174 ruptures in 1000 steps, s_c = 0.05) is run with
    ``neigh_modify every 1 delay 0 check yes`` and skins 0.5, 0.05 and
    0.001 (89, ~600 and 1000 list builds); at 0.001 the lists must have been
    rebuilt at (nearly) every step, and pairs leave the list within one step.  The bridge
    state is keyed by atom IDs, so it must not depend on the rebuilds: the
    per-step bridge, formed and ruptured counts must equal those of skin
    0.5 exactly, positions and velocities to round-off, and no bridge may
    vanish without rupture (the plugin's warning).
    """
    ref = shear(Shear(skin=0.5))
    assert_meaningful(ref)
    assert_invariant(ref.trace, "skin 0.5")
    out = shear(Shear(skin=skin))
    if skin < 0.01:
        builds = neighbor_builds(out.log)
        assert builds >= 0.9 * NSTEPS, f"skin {skin}: only {builds} neighbor list builds"
    assert LOST_WARNING not in out.log, f"skin {skin}: bridges vanished without rupture"
    assert_invariant(out.trace, f"skin {skin}")
    assert_same_run(out, ref, f"skin {skin} vs 0.5")


FLIPPING = Shear(erate=0.5, nx=6, ny=12)
"""Tall, narrow box (lx/ly = 0.29, 144 disks) that flips every 58 steps at erate 0.5."""

MIGRATION_CASES = [
    pytest.param(Shear(), "2 1 1", (NSTEPS,), id="x-split"),
    pytest.param(Shear(temperature=0.2), "1 2 1", (NSTEPS,), id="y-split"),
    pytest.param(replace(FLIPPING, temperature=0.2), "1 2 1", (600,), id="y-split-flips"),
]


@pytest.mark.mpi
@pytest.mark.parametrize(("p", "grid", "runs"), MIGRATION_CASES)
def test_migration_one_vs_two_ranks(
    shear: Callable[..., Output], p: Shear, grid: str, runs: tuple[int, ...]
) -> None:
    """2. One rank and two ranks give the same run, split along x or along y.

    ``processors 2 1 1`` splits along the flow: the disks stream across the
    boundary between the subdomains.  ``processors 1 2 1`` splits along the
    shear gradient: disks cross it by their thermal motion (hence the higher
    temperature) and through the Lees-Edwards boundary, and ghosts across it
    come from the sheared periodic image; with the flipping box also across
    the flips (at least 3).  At least 5 disks must have changed their owning
    rank over the run (dump keyword ``proc``), taking their bridges with them.
    Atoms are created one by one, so their IDs do not depend on the ranks.
    """
    ref = shear(p, runs=runs)
    out = shear(replace(p, processors=grid), nprocs=2, runs=runs)
    assert out.start is not None and out.end is not None
    assert set(out.start["proc"]) == {0, 1}
    migrated = int(np.count_nonzero(out.start["proc"] != out.end["proc"]))
    assert migrated >= 5, f"only {migrated} atoms changed rank; the test needs migration"
    if p.erate == FLIPPING.erate:
        assert flip_steps(out.trace).size >= 3
    assert out.trace["ruptured"][-1] - out.trace["ruptured"][0] >= 20
    assert LOST_WARNING not in out.log
    assert_invariant(out.trace, "2 ranks")
    assert_same_run(out, ref, f"2 ranks ({grid}) vs 1 rank")


def test_bridges_survive_box_flips(shear: Callable[..., Output]) -> None:
    """3. Box flips of ``fix deform ... remap v flip yes`` leave the bridges intact.

    A tall, narrow box (lx/ly = 0.29, 144 disks) sheared at erate 0.5 flips
    every 58 steps.  We check that xy really flipped sign at least 3 times,
    that at every flip step (and its neighbours) the change of the bridge
    count equals formed minus ruptured in that step, that bridges keep
    forming and rupturing between flips, and that the whole run equals the
    same run with ``flip no`` (identical physics, no flips) to round-off.
    The bridges present at step 0 are counted as formed at step 0, so the
    invariant bridges == formed - ruptured holds from the first step on.
    """
    p = FLIPPING
    out = shear(p, runs=(300,))
    ref = shear(replace(p, flip=False), runs=(300,))
    tr = out.trace
    flips = flip_steps(tr)
    assert flips.size >= 3, f"only {flips.size} flips"
    assert np.all(tr["xy"][flips - 1] > 0.0) and np.all(tr["xy"][flips] < 0.0), (
        "xy did not flip sign"
    )
    assert flip_steps(ref.trace).size == 0 and ref.trace["xy"][-1] > 3.0 * tr["xy"].max()
    assert_invariant(tr, "flip yes")
    assert_invariant(ref.trace, "flip no")
    for k in flips:
        for j in range(k - 1, k + 2):
            dnb = tr["bridges"][j] - tr["bridges"][j - 1]
            dnf = tr["formed"][j] - tr["formed"][j - 1]
            dnr = tr["ruptured"][j] - tr["ruptured"][j - 1]
            assert dnb == dnf - dnr, f"step {int(tr['step'][j])}: bridge count jumped by {dnb}"
    for a, b in zip(flips[:-1], flips[1:], strict=True):
        assert tr["formed"][b] > tr["formed"][a] and tr["ruptured"][b] > tr["ruptured"][a]
    assert LOST_WARNING not in out.log
    assert_same_run(out, ref, "flip yes vs flip no", skip=("xy",))


def test_same_run_check_is_sensitive(shear: Callable[..., Output]) -> None:
    """Positive control of :func:`assert_same_run`: it fails on each kind of difference.

    The reference run against copies of itself with one atom's velocity off
    by 1e-6, one position off by 1e-6, one more rupture from step 500 on, or
    the pair energy off by 1e-6 relative.
    """
    ref = shear(Shear())
    assert ref.end is not None
    assert_same_run(ref, ref, "itself")

    def edited(atoms: Atoms | None = None, **columns: NDArray[np.float64]) -> Output:
        return replace(ref, trace={**ref.trace, **columns}, end=atoms or ref.end)

    kick = {**ref.end, "vy": ref.end["vy"] + np.eye(1, len(ref.end["vy"]), 7)[0] * 1e-6}
    moved = {**ref.end, "yu": ref.end["yu"] + np.eye(1, len(ref.end["yu"]), 7)[0] * 1e-6}
    late = np.where(ref.trace["step"] >= 500, 1.0, 0.0)
    cases = [
        (edited(kick), r"velocities relative to the shear flow"),
        (edited(moved), r"yu"),
        (edited(ruptured=ref.trace["ruptured"] + late), r"ruptured differ at \d+ steps"),
        (edited(epair=ref.trace["epair"] * (1.0 + 1e-6)), r"epair"),
    ]
    for case, message in cases:
        with pytest.raises(AssertionError, match=message):
            assert_same_run(case, ref, "edited")


QUIESCENT = Shear(erate=0.0, temperature=0.2)
"""The cohesive system without shear (fixed box), hot enough for ~800 formations
and ~650 ruptures in 1000 steps."""

RESTART_CASES = [
    pytest.param(Shear(), 1, id="sheared-1rank"),
    pytest.param(Shear(processors=ranks(2)), 2, marks=pytest.mark.mpi, id="sheared-2ranks"),
    pytest.param(QUIESCENT, 1, id="quiescent-1rank"),
]


@pytest.mark.parametrize(("p", "nprocs"), RESTART_CASES)
def test_restart_mid_run(
    shear: Callable[..., Output], tmp_path: Path, p: Shear, nprocs: int
) -> None:
    """4. ``write_restart`` / ``read_restart`` mid-run with bridges alive.

    Run B: 500 steps, ``write_restart``; a new LAMMPS instance (plugin
    loaded) reads it, re-issues neighbor settings, fixes and computes (pair
    style and coefficients come from the file) and runs 500 more steps.  At
    the restart there must be stretched bridges (more bridges than touching
    pairs), which only the stored bridge state can restore.

    Reference A: the same two runs in one instance, with a new trace fix for
    the second one, so that both traces include the setup of the second run
    (where the cumulative counters must continue).  Without shear, B must
    also equal one uninterrupted ``run 1000``.  With shear it cannot: every
    new run (restarted or not) re-evaluates the forces at its setup with the
    box that ``fix deform`` set at the *end* of the previous step, whereas
    the uninterrupted run used the box of the step before; this
    LAMMPS-inherent lag (the same with ``pair_style soft``) lets any split
    sheared run deviate from the uninterrupted one.  Counts are compared
    exactly, positions to 1e-8, continuous quantities to 1e-8 relative.
    """
    half = NSTEPS // 2
    ref_dir, run_dir = tmp_path / "ref", tmp_path / "restart"
    restart = run_dir / "mid.restart"
    first = (
        decks.shear_deck(p)
        + decks.observe(run_dir, "first")
        + [f"run {half}"]
        + decks.snapshot(run_dir, "mid")
        + [f"write_restart {restart}"]
    )
    second = (
        [f"processors {p.processors}", f"read_restart {restart}"]
        + decks.shear_dynamics(p)
        + decks.observe(run_dir, "second")
        + [f"run {half}"]
        + decks.snapshot(run_dir, "end")
    )
    decks.run([first, second], run_dir, nprocs)
    reference = (
        decks.shear_deck(p)
        + decks.observe(ref_dir, "first")
        + [f"run {half}", "unfix trace"]
        + decks.trace(ref_dir, "second")
        + [f"run {half}"]
        + decks.snapshot(ref_dir, "end")
    )
    decks.run([reference], ref_dir, nprocs)
    out = load(run_dir, traces=("first", "second"), erate=p.erate)
    ref = load(ref_dir, traces=("first", "second"), erate=p.erate)

    before = decks.read_trace(run_dir / "first.trace")
    mid = decks.read_dump(run_dir / "mid.dump")
    stretched = before["bridges"][-1] - touching(mid, run_dir / "mid.box")
    assert stretched >= 5, f"only {stretched} stretched bridges at the restart"
    after = decks.read_trace(run_dir / "second.trace")
    ref_after = decks.read_trace(ref_dir / "second.trace")
    assert after["step"][0] == ref_after["step"][0] == half
    for name in COUNTS:
        assert after[name][0] == ref_after[name][0], f"{name} not continued by the restart"
    # per-atom halves are summed in another order after reading: round-off
    assert math.isclose(after["dissipated"][0], ref_after["dissipated"][0], rel_tol=1e-12)
    assert LOST_WARNING not in out.log
    assert_invariant(out.trace, "restarted")
    assert_same_run(out, ref, "restarted vs run + run")
    if p.erate == 0.0:
        assert_same_run(out, shear(p, nprocs), "restarted vs uninterrupted")


LOAD_REPEATS = 30
"""Repetitions of the 2-rank restart test under MPI load."""


@pytest.mark.slow
@pytest.mark.mpi
def test_restart_2ranks_repeated_under_mpi_load(
    shear: Callable[..., Output], tmp_path: Path
) -> None:
    """The 2-rank restart case passes 30 times in a row while another 2-rank job runs.

    The load is the sheared system on 2 ranks in the ``lmp`` executable
    (``nice -n 19``), restarted in a loop until the repetitions are done.
    Under such load the runner that exited without ``MPI_Finalize`` once had
    a rank SIGKILLed ("signal 9"); see ``test_runner.py`` for the cause.
    """
    deck = tmp_path / "load.lmp"
    deck.write_text("\n".join([*decks.shear_deck(Shear(processors="1 2 1")), "run 20000"]) + "\n")
    bindir = Path(sys.executable).parent
    cmd = ["nice", "-n", "19", str(bindir / "mpiexec"), "-n", "2", str(bindir / "lmp"),
           "-in", str(deck), "-log", "none", "-screen", "none"]
    stop = threading.Event()
    loads: list[int] = []

    def load() -> None:
        while not stop.is_set():
            with subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True) as proc:
                while proc.poll() is None:
                    if stop.wait(0.2):
                        proc.kill()
                loads.append(proc.returncode)

    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    try:
        p = Shear(processors=ranks(2))
        for k in range(LOAD_REPEATS):
            test_restart_mid_run(shear, tmp_path / f"rep{k}", p, 2)
    finally:
        stop.set()
        thread.join(timeout=60)
    assert loads, "the load job never ran"


CONSECUTIVE_CASES = [
    pytest.param(QUIESCENT, (NSTEPS // 2, NSTEPS // 2), (NSTEPS,), id="quiescent-N+N-vs-2N"),
    pytest.param(
        Shear(),
        (NSTEPS // 2, 0, NSTEPS // 2),
        (NSTEPS // 2, NSTEPS // 2),
        id="sheared-N+0+N-vs-N+N",
    ),
]


@pytest.mark.parametrize(("p", "runs", "ref_runs"), CONSECUTIVE_CASES)
def test_consecutive_runs(
    shear: Callable[..., Output], p: Shear, runs: tuple[int, ...], ref_runs: tuple[int, ...]
) -> None:
    """5. Consecutive ``run`` commands continue the bridges exactly.

    Every ``run`` re-initialises the pair style and evaluates the bridges once
    more at the same positions (setup); this must neither form, rupture nor
    lose any.  Without shear, ``run 500`` + ``run 500`` must equal
    ``run 1000``.  With shear the setup of a new run sees the box that
    ``fix deform`` updated after the last force evaluation (see
    :func:`test_restart_mid_run`), so there the split run is compared with
    the same split plus an extra ``run 0`` (a second setup at the same
    positions and box), which must change nothing.
    """
    ref = shear(p, runs=ref_runs)
    out = shear(p, runs=runs)
    assert_meaningful(ref)
    assert LOST_WARNING not in out.log
    assert_invariant(out.trace, f"runs {runs}")
    assert_same_run(out, ref, f"runs {runs} vs {ref_runs}")


MIXED = (("1", "1", 200.0, 1.0, 0.05), ("2", "2", 300.0, 2.0, 0.1))
"""Two types with different C, Fc, eps; the 1-2 entries come from mixing."""

EXPLICIT = (*MIXED, ("1", "2", 250.0, 1.5, 0.02))
"""As :data:`MIXED` plus an explicit 1-2 entry (not the geometric mean)."""

WRITE_DATA_CASES = [
    pytest.param(MIXED, "", "Pair Coeffs", id="mixed-default"),
    pytest.param(MIXED, "pair ij", "PairIJ Coeffs", id="mixed-pair-ij"),
    # the default 'pair ii' cannot hold an explicit 1-2 entry (LAMMPS warns)
    pytest.param(EXPLICIT, "pair ij", "PairIJ Coeffs", id="explicit-pair-ij"),
]


@pytest.mark.parametrize(("coeffs", "option", "section"), WRITE_DATA_CASES)
def test_write_data_keeps_coefficients(
    make_lmp: Callable[..., Any],
    tmp_path: Path,
    coeffs: tuple[decks.Coeff, ...],
    option: str,
    section: str,
) -> None:
    """6. ``write_data`` stores the coefficients; a new instance needs no ``pair_coeff``.

    Two types with different C, Fc, eps (mixed, or an explicit 1-2 entry),
    written before the first run (``write_data`` initialises the system).
    The data file must contain the coefficient section; read into a new
    instance that defines ``pair_style hertz/capillary`` but issues no
    ``pair_coeff``, the C, Fc, eps, s_c matrices (``extract_pair``) must equal
    the original ones, and so must the pair energy at step 0 and a 300-step
    sheared run started from both (the rupture counts depend on eps).
    """
    p = Shear(coeffs=coeffs)
    data = tmp_path / "system.data"
    orig = make_lmp(log=str(tmp_path / "log0.lammps"))
    orig.commands_list(
        decks.shear_system(p)
        + decks.interaction(coeffs)
        + decks.shear_dynamics(p)
        + decks.observe(tmp_path, "orig")
        + [f"write_data {data} {option}".strip(), "run 300"]
        + decks.snapshot(tmp_path, "orig_end")
    )
    text = data.read_text()
    assert re.search(rf"^{section}\b", text, re.MULTILINE), (
        f"no '{section}' section in the data file"
    )

    copy = make_lmp(log=str(tmp_path / "log1.lammps"))
    copy.commands_list(
        decks.data_system(data)
        + decks.shear_dynamics(p)
        + decks.observe(tmp_path, "copy")
        + ["run 300"]
        + decks.snapshot(tmp_path, "copy_end")
    )
    for name in ("C", "Fc", "eps", "sc"):
        assert copy.extract_pair(name) == orig.extract_pair(name), f"coefficient {name} differs"

    def run_output(name: str) -> Output:
        trace = decks.read_trace(tmp_path / f"{name}.trace")
        end = decks.read_dump(tmp_path / f"{name}_end.dump")
        return Output(trace, None, end, "", tmp_path, p.erate)

    a, b = run_output("copy"), run_output("orig")
    assert b.trace["bridges"][0] > 0 and b.trace["ruptured"][-1] > 0
    assert math.isclose(a.trace["epair"][0], b.trace["epair"][0], rel_tol=1e-12)
    assert_invariant(a.trace, "from data file")
    assert_same_run(a, b, "from data file vs original")


@pytest.mark.parametrize("nprocs", [ONE_RANK, TWO_RANKS])
def test_newton_on_off(shear: Callable[..., Output], nprocs: int) -> None:
    """7. ``newton on`` and ``newton off`` give the same run.

    With ``newton on`` the style computes each pair once (a half list with
    newton on: fewer pairs than the newton-off list, which holds a pair with
    a ghost atom on both sides); the forces on ghosts go back with LAMMPS's
    reverse comm, the bridges formed and ruptured by ghost atoms with the
    style's own.  Through box flips, on 1 rank (periodic images) and on 2
    (ghosts of the other rank), bridge counts must agree exactly at every
    step and the rest to round-off.
    """
    on = shear(Shear(newton=True, processors=ranks(nprocs)), nprocs)
    off = shear(Shear(newton=False, processors=ranks(nprocs)), nprocs)
    assert_meaningful(on)
    assert flip_steps(on.trace).size >= 1
    assert LOST_WARNING not in off.log
    assert_invariant(off.trace, "newton off")
    assert_same_run(off, on, "newton off vs on")
    pairs_on, pairs_off = total_neighbors(on.log), total_neighbors(off.log)
    assert 0 < pairs_on < pairs_off, f"newton on: {pairs_on} pairs, off: {pairs_off}"


@pytest.mark.parametrize("nprocs", [ONE_RANK, TWO_RANKS])
def test_no_bridge_limit(tmp_path: Path, nprocs: int) -> None:
    """8. One disk with 40 bridges: every bridge is counted, also after migration.

    A disk of radius 3.5 with a ring of 40 disks of radius 0.25 touching it
    (overlap 1e-3, at rest; radius 3.5 rather than 3 leaves gaps of 0.09
    between the small disks, so they never touch each other) drifts rigidly
    along +x at speed 2.5 for 1000 steps, from x = 10 to x = 20; on 2 ranks
    it crosses the subdomain boundary at x = 15.  The small disks breathe around contact but never
    separate, so c_ID[1] must equal the number of touching pairs, 40, at
    every step; nothing ruptures.
    """
    nsmall = 40
    stage = (
        decks.cluster_system(nsmall, 3.5, 0.25, 1e-3, processors=ranks(nprocs))
        + decks.interaction([("*", "*", 1000.0, 1.0, 0.05)])
        + decks.cluster_dynamics(2.5, 0.004)
        + decks.observe(tmp_path, "run")
        + decks.snapshot(tmp_path, "start")
        + ["run 1000"]
        + decks.snapshot(tmp_path, "end")
    )
    decks.run([stage], tmp_path, nprocs)
    out = load(tmp_path)
    assert out.start is not None and out.end is not None
    assert touching(out.start, tmp_path / "start.box") == nsmall
    assert touching(out.end, tmp_path / "end.box") == nsmall
    big = int(np.flatnonzero(out.end["id"] == 1)[0])
    assert out.end["xu"][big] == pytest.approx(20.0, abs=0.1)
    if nprocs == 2:
        assert (out.start["proc"][big], out.end["proc"][big]) == (0, 1), "big disk did not migrate"
    tr = out.trace
    assert np.all(tr["bridges"] == nsmall), (
        f"bridges range {tr['bridges'].min()}..{tr['bridges'].max()}"
    )
    assert tr["formed"][-1] == nsmall and tr["ruptured"][-1] == 0
    assert LOST_WARNING not in out.log
    assert_invariant(tr, "cluster")


BAD_INPUTS = [
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff * * 100.0 1.0"],
        r"pair_coeff for hertz/capillary takes 5 arguments 'I J C Fc eps', got 4",
        id="coeff-too-few",
    ),
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff * * 100.0 1.0 0.05 7"],
        r"takes 5 arguments 'I J C Fc eps', got 6",
        id="coeff-too-many",
    ),
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff * * -5 1.0 0.05"],
        r"hardness C = -5 is out of range; it must be >= 0 \(0: bridges only",
        id="C-negative",
    ),
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff * * 100.0 -1.0 0.05"],
        r"bridge force Fc = -1\.0 is out of range; it must be >= 0",
        id="Fc-negative",
    ),
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff * * 100.0 1.0 -0.05"],
        r"rupture energy eps = -0\.05 is out of range; it must be >= 0",
        id="eps-negative",
    ),
    pytest.param(
        ["pair_style hertz/capillary exponent 0"],
        r"exponent n = 0 is out of range; it must be > 0",
        id="exponent-zero",
    ),
    pytest.param(
        ["pair_style hertz/capillary exponent -1.5"],
        r"exponent n = -1\.5 is out of range; it must be > 0",
        id="exponent-negative",
    ),
    pytest.param(
        ["pair_style hertz/capillary exponent"],
        r"keyword 'exponent' needs a value",
        id="exponent-missing",
    ),
    pytest.param(
        ["pair_style hertz/capillary stiffness 3"],
        r"pair_style hertz/capillary: unknown argument 'stiffness'",
        id="unknown-keyword",
    ),
    pytest.param(
        ["pair_style hertz/capillary", "pair_coeff 1 1 100.0 1.0 0.05", "run 0"],
        # LAMMPS checks this before the style's own check and names the pairs
        r"(?s)All pair coeffs are not set.*\b2\s+2: is not set",
        id="coeffs-not-set",
    ),
]


@pytest.mark.parametrize(("commands", "message"), BAD_INPUTS)
def test_bad_input_raises(make_lmp: Callable[..., Any], commands: list[str], message: str) -> None:
    """9. Bad input stops with a LAMMPS error naming the argument and its range.

    Run in this process: a crash instead of an error would kill pytest.
    """
    lmp = make_lmp()
    lmp.commands_list(decks.bad_input_base())
    with pytest.raises(Exception, match=message):
        lmp.commands_list(commands)


def test_bad_input_no_radius(make_lmp: Callable[..., Any]) -> None:
    """9. ``atom_style atomic`` (no radius) is rejected when the run starts."""
    lmp = make_lmp()
    lmp.commands_list(decks.bad_input_base(atom_style="atomic"))
    lmp.commands_list(decks.interaction([("*", "*", 100.0, 1.0, 0.05)]))
    with pytest.raises(Exception, match=r"requires per-atom radius: use 'atom_style sphere'"):
        lmp.command("run 0")


def test_bad_input_box_too_small(make_lmp: Callable[..., Any]) -> None:
    """9. A periodic box narrower than twice the cutoff (2 x 1.1) is rejected, naming both."""
    lmp = make_lmp()
    lmp.commands_list(decks.bad_input_base(box=2.0))
    lmp.commands_list(decks.interaction([("*", "*", 100.0, 1.0, 0.1)]))
    with pytest.raises(
        Exception, match=r"periodic box width 2 along x is below twice the .*cutoff.*\b1\.1\b"
    ):
        lmp.command("run 0")


# ------------------------------------------------ regression tests of bugs found


@pytest.mark.parametrize("atom_map", [True, False], ids=["map", "nomap"])
@pytest.mark.parametrize("skin", [0.3, 0.001])
def test_fast_separation_counts_rupture(tmp_path: Path, skin: float, atom_map: bool) -> None:
    """A bridge stretched beyond s_c + skin within one step still counts as ruptured.

    Two touching disks fly apart at relative speed 1 (0.01 per step, 10 x the
    smaller skin).  The bridge formed at step 0 must be counted as ruptured,
    with about eps dissipated, whether or not the pair is still in the
    neighbor list when the rupture is noticed.
    """
    decks.run(
        [
            decks.pair_system(10.0, 0.0, skin, velocity=0.5, atom_map=atom_map)
            + decks.observe(tmp_path, "run")
            + ["run 20"]
        ],
        tmp_path,
    )
    out = load(tmp_path)
    tr = out.trace
    assert tr["formed"][-1] == 1 and tr["bridges"][-1] == 0
    assert LOST_WARNING not in out.log, f"skin {skin}: the bridge vanished without rupture"
    assert_invariant(tr, f"skin {skin}")
    assert tr["ruptured"][-1] == 1
    assert tr["dissipated"][-1] >= 0.05


def test_second_image_within_neighbor_cutoff_is_refused(tmp_path: Path) -> None:
    """A box in which an atom would see two images of its partner is refused.

    Two bridged disks (pair cutoff 1.05) in a 2.3 x 2.3 periodic box, skin
    0.3: the far image of the partner, at 2.3 - 1 = 1.3, lies inside the
    neighbor cutoff 1.35, so both images would be in the list and the
    bridge, keyed by atom ID, would be ruptured by the far one.  The style
    must stop at the start of the run, naming the width, both cutoffs and
    the fix.
    """
    deck = decks.pair_system(2.3, 0.0, 0.3)
    message = (r"periodic box width 2\.3 along x is below twice the neighbor cutoff "
               r"\(pair cutoff 1\.05 \+ skin = 1\.35\); enlarge the box to more than 2\.7 "
               r"or reduce the skin")
    with pytest.raises(Exception, match=message):
        decks.run([deck + decks.observe(tmp_path, "run") + ["run 10"]], tmp_path)


def test_second_image_beyond_neighbor_cutoff_runs(tmp_path: Path) -> None:
    """The same box with skin 0.05 (neighbor cutoff 1.1 < 1.3) keeps the books right.

    The far image stays out of the list; over 200 steps the touching pair
    keeps its one bridge (nothing ruptures), and the pair energy stays that
    of one bridge near contact (a bridge to the far image would add Fc x 0.3).
    """
    decks.run([decks.pair_system(2.3, 0.0, 0.05) + decks.observe(tmp_path, "run")
               + ["run 200"]], tmp_path)
    out = load(tmp_path)
    assert "Neighbor list builds" in out.log
    tr = out.trace
    assert_invariant(tr, "skin 0.05")
    np.testing.assert_array_equal(tr["bridges"], 1.0)
    np.testing.assert_array_equal(tr["ruptured"], 0.0)
    assert np.all(np.abs(tr["epair"]) < 0.05)


# ------------------------------------- bridges whose partner is unknown on a rank

GHOST_CUTOFF = 1.05 + 0.3
"""Ghost cutoff of :func:`correctness_decks.pair_system`: pair cutoff 1 + s_c plus skin 0.3."""

SEPARATION_CASES = [
    pytest.param("x", 50.0, False, id="x-partner-ghost"),
    pytest.param("x", 90.0, True, id="x-partner-unknown"),
    pytest.param("y", 50.0, False, id="y-partner-ghost"),
    pytest.param("y", 90.0, True, id="y-partner-unknown"),
]


def separation_run(workdir: Path, axis: str, speed: float, nprocs: int) -> Output:
    """Two bridged disks touching across x (or y) = 10 fly apart at ``2 * speed``.

    On 2 ranks (``processors 2 1 1`` or ``1 2 1``) the subdomain boundary at
    10 lies between them.  A snapshot after the first step, when the bridge
    ruptures, is written to ``step1.dump``.
    """
    grid = {1: "* * 1", 2: "2 1 1" if axis == "x" else "1 2 1"}[nprocs]
    deck = decks.pair_system(20.0, 0.0, 0.3, velocity=speed, axis=axis, at=9.5,
                             processors=grid)
    decks.run([deck + decks.observe(workdir, "run") + ["run 1"] + decks.snapshot(workdir, "step1")
               + ["run 2"]], workdir, nprocs)
    return load(workdir)


def assert_exact_rupture(out: Output, ref: Output) -> None:
    """One bridge formed at step 0 and ruptured at step 1, with Fc s dissipated as in ``ref``."""
    tr = out.trace
    assert_invariant(tr, "separation")
    np.testing.assert_array_equal(tr["formed"], 1.0)
    np.testing.assert_array_equal(tr["ruptured"], [0.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(tr["bridges"], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(tr["dissipated"], ref.trace["dissipated"], rtol=1e-12, atol=0)


@pytest.mark.mpi
@pytest.mark.parametrize(("axis", "speed", "unknown"), SEPARATION_CASES)
def test_partner_unknown_on_rank_ruptures_exactly(
    tmp_path: Path, axis: str, speed: float, unknown: bool
) -> None:
    """A bridge across a rank boundary torn apart within one step is one exact rupture.

    Two touching disks on the two sides of the subdomain boundary at 10
    (split along x or along y) separate by 0.01 x 2 x speed in one step.  At
    speed 50 each partner is still a ghost on the other rank (beyond the
    neighbor cutoff, inside the ghost cutoff 1.35); at speed 90 each is
    beyond the ghost cutoff, unknown on the other rank: its owner must
    return the separation.  Either way the run must equal the 1-rank run:
    one rupture at step 1, Fc s dissipated (s = 2 x 0.9 less the bridge's
    pull), no bridge left, no warning.
    """
    ref = separation_run(tmp_path / "one", axis, speed, 1)
    out = separation_run(tmp_path / "two", axis, speed, 2)
    step1 = decks.read_dump(tmp_path / "two" / "step1.dump")
    coord = step1["x" if axis == "x" else "y"]
    assert list(step1["proc"]) == [0, 1], "the disks must be on different ranks"
    beyond = bool(np.all(np.abs(coord - 10.0) > GHOST_CUTOFF))
    assert beyond == unknown, f"partners at {coord}: the case is not reached"
    s = 2.0 * 0.01 * speed
    assert ref.trace["dissipated"][1] == pytest.approx(s, abs=1e-3)
    assert LOST_WARNING not in out.log
    assert_exact_rupture(ref, ref)
    assert_exact_rupture(out, ref)


def test_exact_rupture_check_detects_a_lost_bridge(tmp_path: Path) -> None:
    """Positive control: a bridge end dropped without rupture fails the checks above.

    The real 1-rank run, edited into what the style did before it booked
    unknown partners (each rank dropped its end: no rupture, no energy),
    must fail :func:`assert_exact_rupture`; so must a rupture booked with
    eps instead of Fc s.
    """
    ref = separation_run(tmp_path, "x", 90.0, 1)
    dropped = {**ref.trace, "ruptured": np.zeros(4), "dissipated": np.zeros(4)}
    with pytest.raises(AssertionError, match=r"c_ID\[1\] != c_ID\[3\] - c_ID\[2\]"):
        assert_exact_rupture(replace(ref, trace=dropped), ref)
    eps_only = {**ref.trace, "dissipated": np.array([0.0, 0.05, 0.05, 0.05])}
    with pytest.raises(AssertionError, match=r"Not equal to tolerance"):
        assert_exact_rupture(replace(ref, trace=eps_only), ref)


@pytest.mark.parametrize("atom_map", [True, False], ids=["map", "nomap"])
def test_deleted_partner_is_reported(tmp_path: Path, atom_map: bool) -> None:
    """Positive control of the ``LOST_WARNING`` checks: a deleted partner prints it.

    Two bridged disks; disk 2 is deleted between two runs.  The log must
    carry the warning (so the ``LOST_WARNING not in out.log`` checks look for
    the text the style prints), disk 1 books its half as a rupture without
    energy, and the deleted disk's counters stay, its open bridge counted as
    ruptured by its half: bridges 0, formed 1, ruptured 1, dissipated 0.
    (With an atom map,
    the map kept the deleted ID pointing at an image of disk 1, which was
    once booked as a phantom rupture at s = 9.)
    """
    deck = decks.pair_system(10.0, 0.0, 0.3, atom_map=atom_map)
    decks.run([deck + ["run 5", "group gone id 2", "delete_atoms group gone compress no"]
               + decks.observe(tmp_path, "run") + ["run 5"]], tmp_path)
    out = load(tmp_path)
    assert LOST_WARNING in out.log
    assert re.search(r"1 capillary bridge end\(s\) lost their partner atom \(deleted\)", out.log)
    tr = out.trace
    np.testing.assert_array_equal(tr["bridges"], 0.0)
    np.testing.assert_array_equal(tr["formed"], 1.0)
    np.testing.assert_array_equal(tr["ruptured"], 1.0)
    np.testing.assert_array_equal(tr["dissipated"], 0.0)

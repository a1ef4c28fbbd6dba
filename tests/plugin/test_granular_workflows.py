"""``hertz/capillary`` inside LAMMPS's own granular workflows.

Each test runs a scene of the kind LAMMPS's ``examples/granular`` decks are
made of (:mod:`granular_decks`), with the real plugin, and asserts an invariant
that a plugin which loses track of its bridges would break:

* ``c_ID[1] = c_ID[3] - c_ID[2]`` (bridges = formed - ruptured) at every step;
* at the end of a run, every touching pair is bridged and no bridge is longer
  than s_c, counted from the positions (:func:`assert_bridges_match_geometry`);
* a renumbering of atom IDs changes nothing: the run equals the same run
  without renumbering to the bit (the IDs enter no arithmetic), and the
  cumulative counters do not jump;
* a restart, or 2 ranks with ``fix balance``, equals the uninterrupted
  1-rank run to round-off.

Positive controls, run once with the plugin as it was before these
workflows were supported (``WETGRAN_PLUGIN`` pointing at that build): 17 of
the 18 tests failed (all but :func:`test_diameter_set_between_runs_is_fine`),
one of them by a segmentation fault (the partner lookup after a restart).
Without help the pour tests stopped at the first run ("all atoms have radius
0"); with one atom of each type created first, ``delete_atoms`` of the slab
took the dissipated energy from 200.3 to 289.0 (``compress yes``,
``reset_atoms id``) or down to 160.9 (``compress no``, the deleted atoms'
halves gone) and the formed count from 3780 to 3031.5; C = 0 was refused by
``pair_coeff``; a radius grown by ``fix adapt`` ran on silently; a deleted
partner's ID taken by a new atom left half a bridge.

Tolerances: as in ``test_correctness.py``, counts must agree exactly, other
quantities of equivalent runs that sum in another order (restart, 2 ranks,
two pair styles instead of one) to :data:`REL_TOL` relative to their largest
magnitude.  The scenes are granular flows under gravity whose round-off
grows by chaos; over the windows used here (<= 300 steps) the differences
stay below 1e-10, while one bridge formed differently changes the energies
by ~Fc s_c = 0.05 (relative ~1e-4).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import correctness_decks
import granular_decks as g
from granular_decks import Scene

REL_TOL = 1e-8
"""Tolerance of non-count trace columns of equivalent runs (relative)."""

SCENES = [pytest.param(Scene(dimension=2), id="2d"), pytest.param(Scene(dimension=3), id="3d")]

Trace = dict[str, NDArray[np.float64]]


def run(stages: list[list[str]], workdir: Path, nprocs: int = 1) -> str:
    """Run ``stages`` (one fresh LAMMPS each) and return the text of their logs."""
    correctness_decks.run(stages, workdir, nprocs)
    return "".join(p.read_text() for p in sorted(workdir.glob("log*.lammps")))


def assert_invariant(tr: Trace, what: str) -> None:
    """Bridges = formed - ruptured at every traced step."""
    np.testing.assert_array_equal(tr["bridges"], tr["formed"] - tr["ruptured"],
                                  err_msg=f"{what}: bridges != formed - ruptured")


def assert_same(a: Trace, b: Trace, what: str, exact: bool = False) -> None:
    """Two traces of equivalent runs agree: counts exactly, the rest to REL_TOL (or exactly)."""
    np.testing.assert_array_equal(a["step"], b["step"], err_msg=f"{what}: steps")
    for name in g.TRACE_COLUMNS[1:]:
        if exact or name in g.COUNTS:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{what}: {name}")
        else:
            scale = max(float(np.max(np.abs(b[name]))), 1e-300)
            err = float(np.max(np.abs(a[name] - b[name]))) / scale
            assert err <= REL_TOL, f"{what}: {name} differs by {err:.3g} (relative)"


def assert_bridges_match_geometry(dump: Path, tr: Trace, scene: Scene) -> None:
    """At the last force evaluation, every touching pair is bridged, every bridge <= s_c.

    The bridge rule is applied at every force evaluation, and the final
    positions are those of the last one: so the number of bridges lies between
    the number of touching pairs (s <= 0) and the number of pairs within s_c.
    A pair the neighbor list misses (a cutoff that does not cover the radii)
    touches without a bridge and breaks the lower bound.
    """
    s = g.separations(g.read_dump(dump), scene)
    touching = int(np.count_nonzero(s <= 0.0))
    within = int(np.count_nonzero(s <= g.EPS / g.FC))
    bridges = tr["bridges"][-1]
    assert touching > 0, "no contacts: the case is not reached"
    assert touching <= bridges <= within, (
        f"{bridges} bridges, but {touching} touching pairs and {within} pairs within s_c"
    )


# ----------------------------------------------------------------- fix pour


@pytest.mark.parametrize("scene", SCENES)
def test_pour_into_an_empty_box(tmp_path: Path, scene: Scene) -> None:
    """``fix pour`` into an empty box: the cutoff covers the radii the fix will insert.

    The first run starts with no atom at all; both types are poured with
    different diameters (type 2 up to 1.05, type 1 up to 0.75).  Every grain
    arrives, bridges form and rupture, the invariant holds at every step, and
    the final bridges agree with the geometry.  Failed on the plugin before
    (the first run stopped: "all atoms have radius 0").
    """
    log = run([[*g.poured(scene, tmp_path, steps=8000), *g.snapshot(tmp_path, "end")]],
              tmp_path)
    tr = g.read_trace(tmp_path / "pour.trace")
    assert tr["atoms"][0] == 0
    assert tr["atoms"][-1] == 2 * scene.per_type, "not every grain was inserted"
    assert tr["ruptured"][-1] > 0 and tr["bridges"][-1] > 0, "no bridge events"
    assert_invariant(tr, "pour")
    assert_bridges_match_geometry(tmp_path / "end.dump", tr, scene)
    # every rupture dissipates at least eps (Fc s with s > s_c)
    assert tr["dissipated"][-1] >= g.EPS * tr["ruptured"][-1]
    assert "radius 0" not in log


def test_no_radius_anywhere_is_an_error(tmp_path: Path) -> None:
    """An empty box without an insertion fix has no radius to set the cutoff from."""
    scene = Scene()
    with pytest.raises(Exception, match=r"no atom of types 1-2 has a radius > 0 and no fix pour"):
        run([[*g.box(scene), *g.contact(scene), *g.fixes(scene), "run 10"]], tmp_path)


# ------------------------------------------------------- atom IDs that change


def settled_and_cut(scene: Scene, workdir: Path, delete: str) -> list[str]:
    """Pour, then ``delete`` (commands) a slab inside the pile, traced as ``after``."""
    lo, hi = (1.5, 2.5)
    if scene.dimension == 3:
        slab = f"region slab block INF INF INF INF {lo} {hi}"
    else:
        slab = f"region slab block INF INF {lo} {hi} INF INF"
    return [
        *g.poured(scene, workdir, steps=4000),
        slab,
        "group slab region slab",
        *delete.split("\n"),
        *g.trace(workdir, "after"),
        "run 300",
    ]


RENUMBERINGS = {
    "compress_yes": "delete_atoms group slab",
    "reset_atoms_id": "delete_atoms group slab compress no\nreset_atoms id",
    "reset_atoms_id_sorted": "delete_atoms group slab compress no\nreset_atoms id sort yes",
}


@pytest.fixture(scope="module")
def compress_no(tmp_path_factory: pytest.TempPathFactory) -> tuple[Trace, Trace]:
    """The reference: the slab deleted with ``compress no`` (IDs keep their values)."""
    workdir = tmp_path_factory.mktemp("compress_no")
    run([settled_and_cut(Scene(), workdir, "delete_atoms group slab compress no")], workdir)
    return g.read_trace(workdir / "pour.trace"), g.read_trace(workdir / "after.trace")


def test_deletion_keeps_the_counters(compress_no: tuple[Trace, Trace]) -> None:
    """``delete_atoms`` (``compress no``) of atoms with a bridge history.

    The deleted atoms' halves of the formations, ruptures and dissipated
    energy stay in the tally: formed and dissipated are continuous, and every
    bridge to a deleted atom counts as one rupture without energy, so that
    bridges + ruptured is continuous and the invariant holds.  Failed on the
    plugin before (formed and dissipated dropped by the deleted halves).
    """
    before, after = compress_no
    assert after["atoms"][0] < before["atoms"][-1], "nothing deleted: the case is not reached"
    assert after["bridges"][0] < before["bridges"][-1], "no bridge was cut by the deletion"
    assert after["formed"][0] == before["formed"][-1]
    # the deleted halves are summed apart from the others now: round-off
    assert after["dissipated"][0] == pytest.approx(before["dissipated"][-1], rel=1e-14, abs=0)
    assert (after["bridges"][0] + after["ruptured"][0]
            == before["bridges"][-1] + before["ruptured"][-1])
    assert_invariant(after, "after deletion")


@pytest.mark.parametrize("name", list(RENUMBERINGS))
def test_renumbered_ids_are_followed(tmp_path: Path, compress_no: tuple[Trace, Trace],
                                     name: str) -> None:
    """``delete_atoms`` with ``compress yes``, ``reset_atoms id``: the run of ``compress no``.

    The IDs enter no arithmetic, so the run after the renumbering must equal
    the ``compress no`` run to the bit, the counters included.  Failed on the
    plugin before: the stored partner IDs named other atoms, and the
    dissipated energy jumped at the renumbering.
    """
    run([settled_and_cut(Scene(), tmp_path, RENUMBERINGS[name])], tmp_path)
    ref_before, ref_after = compress_no
    before = g.read_trace(tmp_path / "pour.trace")
    after = g.read_trace(tmp_path / "after.trace")
    assert_same(before, ref_before, f"{name}: before", exact=True)
    assert_same(after, ref_after, f"{name} vs compress no", exact=True)
    assert after["dissipated"][0] == pytest.approx(before["dissipated"][-1], rel=1e-14, abs=0)


def test_arbitrary_permutation_of_ids_is_followed(tmp_path: Path) -> None:
    """IDs permuted from Python (any command that reassigns tags): the same run.

    The IDs of all atoms are reversed between two runs through the library
    interface; the next run must equal the run without the permutation.
    """
    scene = Scene()
    import wetgran  # noqa: PLC0415  (loads MPI and LAMMPS)

    traces = []
    for permute in (False, True):
        workdir = tmp_path / ("permuted" if permute else "plain")
        workdir.mkdir()
        lmp = wetgran.launch()
        try:
            lmp.commands_list([*g.poured(scene, workdir, steps=4000)])
            if permute:
                ids = lmp.numpy.extract_atom("id")
                nlocal = lmp.extract_global("nlocal")
                ids[:nlocal] = int(lmp.get_natoms()) + 1 - ids[:nlocal]
            lmp.commands_list([*g.trace(workdir, "after"), "run 200"])
        finally:
            lmp.close()
        traces.append(g.read_trace(workdir / "after.trace"))
    assert traces[1]["bridges"][0] > 0
    assert_same(traces[1], traces[0], "permuted IDs vs plain", exact=True)


def test_new_atom_taking_a_deleted_partners_id(tmp_path: Path) -> None:
    """``create_atoms`` between runs, in contact and where a deleted atom's ID is reused.

    Two bridged disks (IDs 1, 2) and a third (ID 3) bridged to disk 2.
    Disk 3 is deleted with ``compress no``; a new disk created far away gets
    ID 3 again (the next free ID), and another new disk touches disk 1.  The
    bridge 2-3 is a rupture without energy (its partner is gone), not a
    rupture at the new disk's distance; the new contact forms a bridge.
    """
    deck = correctness_decks.pair_system(12.0, -0.02, 0.3, at=3.0)
    run([[
        *deck,
        "create_atoms 1 single 4.96 6.0 0.0",
        "set atom 3 diameter 1.0",
        "compute cap all pair hertz/capillary",
        "variable natoms equal atoms",
        "run 1",
        "group gone id 3",
        "delete_atoms group gone compress no",
        "create_atoms 1 single 9.5 10.0 0.0",
        "create_atoms 1 single 3.0 6.98 0.0",
        "set atom 3*4 diameter 1.0",
        f"fix trace all ave/time 1 1 1 v_natoms c_cap[1] c_cap[2] c_cap[3] c_cap[4] "
        f"file {tmp_path / 'after.trace'} format \" %.17g\"",
        "run 1",
    ]], tmp_path)
    rows = np.loadtxt(tmp_path / "after.trace", comments="#", ndmin=2)
    natoms, bridges, ruptured, formed, dissipated = rows[0, 1:]
    assert natoms == 4
    # before: bridges 1-2 and 2-3 (formed 2); the deleted disk's half of 2-3
    # is booked at its deletion, disk 2's half when its partner turns out to
    # be gone: one rupture, no energy; the new disk 4 touches disk 1: formed 3
    assert (bridges, formed, ruptured) == (2.0, 3.0, 1.0)
    assert dissipated == 0.0


def test_deleted_partner_beyond_the_atom_map_after_a_restart(tmp_path: Path) -> None:
    """A bridge to a deleted atom whose ID lies beyond the atom map of a restart.

    Disks 1 and 2 are bridged; disk 2, the largest ID, is deleted with
    ``compress no`` and the state is written to a restart file.  Read back,
    the atom map covers ID 1 only; disk 1's partner ID 2 must be found missing
    (a rupture without energy), not looked up past the map's end.  On the
    plugin before, the deleted disk took its half of the formation (formed
    0.5, ruptured 0.5).  Without the range check of the lookup,
    :func:`test_frictional_wet_grains` crashed in it (segmentation fault).
    """
    restart = tmp_path / "one.restart"
    run([[*correctness_decks.pair_system(10.0, -0.02, 0.3, at=3.0), "run 2",
          "group gone id 2", "delete_atoms group gone compress no",
          f"write_restart {restart}"]], tmp_path)
    log = run([[f"read_restart {restart}", "compute cap all pair hertz/capillary",
                "thermo_style custom step atoms c_cap[1] c_cap[2] c_cap[3] c_cap[4]",
                "thermo_modify norm no", "fix integrate all nve", "run 2"]], tmp_path)
    assert re.search(r"1 capillary bridge end\(s\) lost their partner atom", log)
    last = thermo_blocks(log)[-1][-1]
    np.testing.assert_array_equal(last[1:], [1.0, 0.0, 1.0, 1.0, 0.0])


# --------------------------------------------------------- radii and cutoff


def test_radius_grown_during_a_run_stops_it(tmp_path: Path) -> None:
    """``fix adapt ... diameter`` beyond the radius the cutoff was set with: an error.

    The error names the atom, its type and both radii.  On the plugin before,
    the run went on, with pairs beyond the cutoff missing.
    """
    # atom_style sphere 1: radii that change during a run
    deck = [("atom_style sphere 1" if c == "atom_style sphere" else c)
            for c in correctness_decks.pair_system(12.0, 0.5, 0.3)]
    with pytest.raises(Exception, match=r"atom \d+ of type 1 has radius 0\.5\d*, larger than "
                                        r"0\.5, the largest radius of type 1"):
        run([[*deck, "variable d equal 1.0+0.001*step",
              "fix grow all adapt 1 atom diameter v_d reset no", "run 20"]], tmp_path)


def test_diameter_set_between_runs_is_fine(tmp_path: Path) -> None:
    """``set ... diameter`` between runs: the next run sets its cutoff anew."""
    deck = correctness_decks.pair_system(12.0, 0.05, 0.3)
    log = run([[*deck, "compute cap all pair hertz/capillary",
                "thermo_style custom step c_cap[1]", "thermo_modify norm no", "run 5",
                "set atom 1 diameter 1.2", "run 5"]], tmp_path)
    assert "ERROR" not in log
    # the disks now overlap (0.05 gap, 0.1 larger radius): a bridge formed
    last = [line.split() for line in log.splitlines() if re.match(r"^\s+10\s", line)]
    assert float(last[-1][1]) == 1.0


# ------------------------------------------------------- restart and ranks


def test_restart_after_renumbering_equals_continuous_run(tmp_path: Path) -> None:
    """``write_restart`` right after ``delete_atoms`` (``compress yes``), before any run.

    The restart file holds partner IDs of before the renumbering; read back,
    they are translated as in the continuous run, and the deleted atoms'
    counters come back with the file (global restart data of the bridge
    store).  Restarted and continuous runs agree: counts exactly, the rest
    to round-off.
    """
    scene = Scene()
    cont, rest = tmp_path / "continuous", tmp_path / "restarted"
    restart = rest / "mid.restart"
    rest.mkdir()
    region = "region slab block INF INF INF INF 1.5 2.5"
    run([[*g.poured(scene, cont, steps=4000), region, "group slab region slab",
          "delete_atoms group slab", f"write_restart {restart}", *g.trace(cont, "after"),
          "run 300"]], cont)
    run([[f"read_restart {restart}", *g.contact(scene),
          *g.fixes(scene), *g.observe(rest, "after"), "run 300"]], rest)
    a, b = g.read_trace(rest / "after.trace"), g.read_trace(cont / "after.trace")
    assert a["ruptured"][0] > 0 and a["bridges"][0] > 0
    assert_invariant(a, "restarted")
    assert_same(a, b, "restarted vs continuous")


@pytest.mark.mpi
def test_two_ranks_with_balance_equal_one_rank(tmp_path: Path) -> None:
    """2 ranks with ``fix balance`` and a ``delete_atoms`` equal 1 rank.

    From one restart file of a poured pile, 100 steps with ``fix balance``
    (shift xy every 50 steps), a slab deleted with the default ``compress
    yes`` (whose new IDs depend on the ranks, so the gather of renamed IDs
    across ranks is exercised), then 200 steps.  The traces agree: counts
    exactly, the rest to round-off.
    """
    scene = Scene()
    start = tmp_path / "start"
    start.mkdir()
    restart = start / "poured.restart"
    run([[*g.poured(scene, start, steps=4000), f"write_restart {restart}"]], start)
    traces = []
    for nprocs in (1, 2):
        workdir = tmp_path / f"np{nprocs}"
        workdir.mkdir()
        run([[f"read_restart {restart}", *g.contact(scene), *g.fixes(scene),
              "fix bal all balance 50 1.0 shift xy 5 1.1", *g.observe(workdir, "run"), "run 100",
              "region slab block INF INF INF INF 1.5 2.5", "group slab region slab",
              "delete_atoms group slab", "run 200"]], workdir, nprocs)
        traces.append(g.read_trace(workdir / "run.trace"))
    one, two = traces
    assert two["atoms"][-1] < two["atoms"][0], "nothing deleted"
    assert_invariant(two, "2 ranks")
    assert_same(two, one, "2 ranks vs 1 rank")


# -------------------------------------------------- friction: hybrid/overlay


def test_bridges_only_under_hybrid_overlay_equal_the_full_style(tmp_path: Path) -> None:
    """``granular hertz`` + ``hertz/capillary`` with C = 0 = ``hertz/capillary`` with C = k.

    LAMMPS's granular Hertz law without damping and friction is the style's
    repulsion with n = 3/2 (F = k sqrt(R_eff) delta^(3/2)), so the
    composition must give the run of the full style, to round-off (the two
    sub-styles add their forces separately).  On the plugin before, C = 0
    was refused by ``pair_coeff``.
    """
    scene = Scene(per_type=120)
    traces = []
    for composed in (False, True):
        workdir = tmp_path / ("composed" if composed else "full")
        workdir.mkdir()
        if composed:
            contact = [
                "comm_modify vel yes",
                "pair_style hybrid/overlay granular hertz/capillary",
                "pair_coeff * * granular hertz 1e5 0.0 tangential linear_nohistory 0.0 0.0 "
                "damping viscoelastic",
                f"pair_coeff * * hertz/capillary 0.0 {g.FC} {g.EPS}",
            ]
        else:
            contact = ["comm_modify vel yes", "pair_style hertz/capillary exponent 1.5",
                       f"pair_coeff * * 1e5 {g.FC} {g.EPS}"]
        contact += ["neighbor 0.2 bin", "neigh_modify delay 0 every 1 check yes"]
        run([[*g.box(scene), *contact, *g.fixes(scene), *g.pour(scene),
              *g.observe(workdir, "pour"), "run 1500"]], workdir)
        traces.append(g.read_trace(workdir / "pour.trace"))
    full, composed = traces
    assert full["ruptured"][-1] > 0
    assert_invariant(composed, "composed")
    assert_same(composed, full, "hybrid/overlay with C = 0 vs the full style")


def test_two_instances_keep_their_own_bridges(tmp_path: Path) -> None:
    """Two ``hertz/capillary`` of one ``pair_style hybrid`` each keep their own bridges.

    The second one is weighted 0 (``hybrid/scaled``) and ruptures at 2 s_c: the run
    must be the run of the first style alone (counts exactly; energies to round-off,
    as ``hybrid/scaled`` sums the forces in another order), and the
    second one's bridges form with the first's (on the same contacts) but live longer.
    Sharing one bridge store, as the plugin did before, mixes the two rupture rules.
    """
    scene = Scene(per_type=120)
    common = ["neighbor 0.2 bin", "neigh_modify delay 0 every 1 check yes"]
    single = ["pair_style hertz/capillary", f"pair_coeff * * 1e5 {g.FC} {g.EPS}", *common]
    scaled = ["pair_style hybrid/scaled 1.0 hertz/capillary 0.0 hertz/capillary",
              f"pair_coeff * * hertz/capillary 1 1e5 {g.FC} {g.EPS}",
              f"pair_coeff * * hertz/capillary 2 1e5 {g.FC} {2 * g.EPS}", *common]
    traces = {}
    for name, contact in (("single", single), ("scaled", scaled)):
        workdir = tmp_path / name
        workdir.mkdir()
        watch = g.observe(workdir, "pour")
        if name == "scaled":
            watch = [line.replace("pair hertz/capillary", "pair hertz/capillary 1")
                     for line in watch]
            watch += ["compute cap2 all pair hertz/capillary 2",
                      "fix trace2 all ave/time 1 1 1 v_natoms c_ke c_erot c_cap2[1] "
                      "c_cap2[2] c_cap2[3] c_cap2[4] c_cap2[5] "
                      f"file {workdir / 'second.trace'} format \" %.17g\""]
        run([[*g.box(scene), *contact, *g.fixes(scene), *g.pour(scene), *watch,
              "run 1500"]], workdir)
        traces[name] = g.read_trace(workdir / "pour.trace")
    second = g.read_trace(tmp_path / "scaled" / "second.trace")
    assert traces["single"]["ruptured"][-1] > 0, "no rupture: the case is not reached"
    assert_same(traces["scaled"], traces["single"], "first of two instances vs alone")
    assert_invariant(second, "second instance")
    np.testing.assert_array_equal(second["formed"][1:] > 0, traces["single"]["formed"][1:] > 0)
    assert np.all(second["ruptured"] <= traces["single"]["ruptured"])
    assert second["bridges"][-1] > traces["single"]["bridges"][-1], (
        "the second instance's longer bridges are not its own")


@pytest.mark.parametrize("scene", [pytest.param(Scene(dimension=2, friction=True), id="2d"),
                                   pytest.param(Scene(dimension=3, friction=True), id="3d")])
def test_frictional_wet_grains(tmp_path: Path, scene: Scene) -> None:
    """Mindlin friction and Tsuji damping from ``granular``, bridges with C = 0.

    Poured into an empty box, with a slab deleted (default ``compress yes``)
    and a restart in between: the bridges follow all of it (invariant at
    every step, geometry at the end, no jump of the counters at the
    deletion), and friction acts (the grains rotate, which the central
    forces of ``hertz/capillary`` alone cannot cause).
    """
    lo, hi = 1.5, 2.5
    slab = (f"region slab block INF INF INF INF {lo} {hi}" if scene.dimension == 3
            else f"region slab block INF INF {lo} {hi} INF INF")
    restart = tmp_path / "wet.restart"
    run([[*g.poured(scene, tmp_path, steps=8000), slab, "group slab region slab",
          "delete_atoms group slab", f"write_restart {restart}"]], tmp_path)
    run([[f"read_restart {restart}", *g.contact(scene), *g.fixes(scene),
          *g.observe(tmp_path, "after"), "run 500", *g.snapshot(tmp_path, "end")]],
        tmp_path)
    before = g.read_trace(tmp_path / "pour.trace")
    after = g.read_trace(tmp_path / "after.trace")
    assert after["atoms"][0] < before["atoms"][-1], "nothing deleted"
    assert after["formed"][0] == before["formed"][-1]
    assert after["dissipated"][0] == pytest.approx(before["dissipated"][-1], rel=1e-14)
    for tr, what in ((before, "pour"), (after, "after restart")):
        assert_invariant(tr, what)
    assert np.max(before["erot"]) > 0.0, "no rotation: friction is not acting"
    assert_bridges_match_geometry(tmp_path / "end.dump", after, scene)


# ---------------------------------------------------------- the example deck

EXAMPLE = Path(__file__).resolve().parents[2] / "inputs" / "examples" / "wet_drum.lmp"


def thermo_blocks(log: str) -> list[NDArray[np.float64]]:
    """The thermo table of every run in a LAMMPS log, as arrays."""
    blocks, rows = [], None
    for line in log.splitlines():
        if line.startswith("   Step") or line.split()[:1] == ["Step"]:
            rows = []
        elif rows is not None and line.startswith("Loop time"):
            blocks.append(np.array(rows))
            rows = None
        elif rows is not None:
            try:
                rows.append([float(v) for v in line.split()])
            except ValueError:
                pass  # a warning between thermo lines
    return blocks


def test_example_wet_drum(tmp_path: Path) -> None:
    """``inputs/examples/wet_drum.lmp``, shortened: pour, delete (default compress), rotate.

    The thermo of the two runs is continuous across the deletion (formed,
    dissipated; bridges + ruptured), bridges = formed - ruptured on every
    thermo line, and the drum turns (the grains rotate).
    """
    log = run([["variable per_type index 150", "variable pour_steps index 6000",
                "variable spin_steps index 2000", f"include {EXAMPLE}"]], tmp_path)
    pour, spin = thermo_blocks(log)
    deleted = re.search(r"Deleted (\d+) atoms", log)
    assert deleted and int(deleted.group(1)) > 0, "delete_atoms deleted nothing"
    # columns: step atoms ke erot ebridge bridges ruptured formed dissipated
    for block in (pour, spin):
        np.testing.assert_array_equal(block[:, 5], block[:, 7] - block[:, 6])
    assert pour[-1, 1] == 300 and spin[0, 1] == pour[-1, 1] - int(deleted.group(1))
    # as printed (8 digits; one rupture dissipates eps = 0.02-0.05, about 1e-3 of the tally)
    assert spin[0, 7] == pour[-1, 7]
    assert spin[0, 8] == pour[-1, 8]
    assert spin[0, 5] + spin[0, 6] == pour[-1, 5] + pour[-1, 6]
    assert pour[-1, 5] > 0 and spin[-1, 6] > spin[0, 6], "no bridges, or none ruptured"
    assert np.all(spin[1:, 3] > 0.0), "the grains do not rotate"

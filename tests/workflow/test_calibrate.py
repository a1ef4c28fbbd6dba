"""The calibration of the error model: the reduction of study rows, the error model it
builds, ``wetgran calibrate``'s errors and its refusal to overwrite the shipped model."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from wetgran.calibration import (
    Runs,
    calibrate,
    error_model,
    is_shipped,
    point,
    reduce_rows,
    shipped_error_model,
    studies,
    table_rows,
    write_error_model,
)
from wetgran.calibration.point import (
    add_point,
    calibrate_point,
    calibration_offer,
    point_studies,
)
from wetgran.calibration.studies import Study
from wetgran.cli import main
from wetgran.params import n_particles
from wetgran.scene import Scene
from wetgran.target import ErrorModel, load_error_model, plan
from wetgran.target import shipped as shipped_module
from wetgran.target.shipped import shipped_scenes

TABLE = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "bench_calibration.json"
"""The stored table of the calibration that the shipped error model was reduced from."""
SPHERES = Scene(3)
FRICTION = Scene(2, 0.5)
POINT_3D = (0.58, 0.05)


def _shipped_bytes() -> dict[str, bytes]:
    """The content of every shipped error model, by scene name."""
    return {s.name: shipped_error_model(s).read_bytes() for s in shipped_scenes()}
PROVENANCE = ("source",)
"""Keys of the error model that name how and when it was reduced, not what it holds."""


def _study(name: str) -> Study:
    return next(s for s in studies() if s.name == name)


def _row(name: str | Study, sigma_y: float, err: float, *, failed: int = 0) -> dict[str, Any]:
    """A study row as :func:`wetgran.calibration.reduce_study` makes it (CPU time 1 s per
    1e6 atom-steps)."""
    s = _study(name) if isinstance(name, str) else name
    return {"name": s.name, "phi": s.phi, "eps": s.eps, "length": s.length,
            "model": s.model.name, "integrator": s.model.integrator, "dt": s.model.dt,
            "C": s.model.C, "exponent": s.model.exponent,
            "rates": [float(r) for r in s.ladder.rates],
            "strain_per_rate": s.ladder.strain_per_rate[0],
            "transient_strain": s.ladder.transient_strain, "seeds": s.seeds,
            "sigma_y": sigma_y, "sigma_y_err": err, "rel_err": err / sigma_y,
            "rel_sd_per_seed": err * math.sqrt(s.seeds) / sigma_y,
            "flags": ["overlap"] if failed else [], "failed_runs": failed, "timed_runs": s.seeds,
            "cpu_s": 1.0, "cpu_s_finished": 1.0, "atom_steps_finished": 1e6,
            "cpu_per_atom_step": 1e-6, "rung_block_error": None}


def _without(model: Mapping[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    out = {k: v for k, v in model.items() if k not in keys}
    converged = dict(out["reference"]["converged"])
    converged.pop("source")
    return {**out, "reference": {**out["reference"], "converged": converged}}


def test_the_stored_table_reduces_to_the_shipped_error_model() -> None:
    """Every number of the shipped model comes back from the stored rows; only the text
    of how it was reduced (``source``, ``reference.converged.source``) is not compared."""
    cal = reduce_rows(Runs([]), table_rows(TABLE), "bench_calibration.json")
    shipped = json.loads(shipped_error_model().read_text())
    assert _without(cal.model, PROVENANCE) == _without(shipped, PROVENANCE)
    assert sum(r is not None for r in cal.rows.values()) == 86


def test_error_model_of_small_rows() -> None:
    """The soft model's bias against the reference, its noise, the finite-size term and
    the seed scatter at phi 0.8, eps 0.01, from three rows."""
    rows = {"ref_quick_0.8_0.01": _row("ref_quick_0.8_0.01", 0.100, 0.001),
            "cheap_quick_0.8_0.01": _row("cheap_quick_0.8_0.01", 0.104, 0.002),
            "cheap_L40_0.8_0.01": _row("cheap_L40_0.8_0.01", 0.110, 0.0011)}
    doc = error_model(rows, "three rows")
    em = ErrorModel.from_dict(doc)
    soft = next(m for m in em.models if m.name == "soft")
    (bias,) = soft.bias
    assert bias.value == pytest.approx(0.04)
    assert bias.noise == pytest.approx(math.hypot(0.01, 0.02 / 1.04))
    assert soft.cpu_per_atom_step == pytest.approx(1e-6)
    (finite,) = em.finite_size
    assert (finite.length, finite.against) == (20.0, 40.0)
    assert finite.value == pytest.approx(0.104 / 0.110 - 1)
    assert em.model_term(soft, 0.8, 0.01, 20.0).status == "measured"
    (scatter,) = em.seed_scatter
    assert scatter["rel_sd"] == pytest.approx(0.002 * 4 / 0.104)


def test_a_model_with_a_failed_run_is_not_stable() -> None:
    rows = {"ref_quick_0.8_0.01": _row("ref_quick_0.8_0.01", 0.100, 0.001),
            "cheap_quick_0.8_0.01": _row("cheap_quick_0.8_0.01", 0.104, 0.002),
            "soft10_0.8_0.01": _row("soft10_0.8_0.01", 0.09, 0.002, failed=1)}
    em = ErrorModel.from_dict(error_model(rows, "two rows"))
    soft10 = next(m for m in em.models if m.name == "soft10")
    assert not soft10.stable and not soft10.bias
    assert "fails the run guards: 1 of 8 seeds at phi 0.8, eps 0.01 (overlap)" in soft10.note


@pytest.mark.parametrize(("change", "carried"), [
    ({}, True),
    ({"seeds": 4}, False),
    ({"dt": 0.001}, False),
    ({"length": 40.0}, False),
], ids=["same", "other seeds", "other dt", "other box"])
def test_a_row_is_carried_from_the_table_only_with_its_study_settings(
        change: dict[str, Any], carried: bool) -> None:
    row = {**_row("cheap_quick_0.8_0.01", 0.104, 0.002), **change}
    earlier = {"ref_quick_0.8_0.01": _row("ref_quick_0.8_0.01", 0.100, 0.001),
               "soft_s1_0.8_0.01": _row("soft_s1_0.8_0.01", 0.102, 0.003),
               "cheap_quick_0.8_0.01": row}
    cal = reduce_rows(Runs([]), earlier, "earlier.json")
    got = cal.rows["cheap_quick_0.8_0.01"]
    assert (got is not None) is carried
    if carried:
        assert got["from_table"] == "earlier.json"
        assert "3 from the table earlier.json" in cal.source


def _stored(tmp_path: Path) -> list[str]:
    """A reduction of the stored table into ``tmp_path``: the options of ``calibrate``."""
    return ["calibrate", "--reduce-only", "--out", str(tmp_path / "none.h5"),
            "--rows-from", str(TABLE), "--model-out", str(tmp_path / "model.json"),
            "--results-out", str(tmp_path / "table.json")]


def test_calibrate_reduces_the_stored_table_and_reads_its_own_table_back(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_stored(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "86 of 89 studies reduced" in out and "ref_quick_0.8_0.01" in out
    first = json.loads((tmp_path / "model.json").read_text())
    assert first["source"].startswith(f"wetgran calibrate --reduce-only --out none.h5  "
                                      f"--rows-from {TABLE.name} (")
    load_error_model(tmp_path / "model.json")  # the target mode reads it
    again = tmp_path / "again"
    again.mkdir()
    argv = _stored(again)
    argv[argv.index("--rows-from") + 1] = str(tmp_path / "table.json")
    assert main(argv) == 0
    second = json.loads((again / "model.json").read_text())
    assert _without(second, PROVENANCE) == _without(first, PROVENANCE)


BAD = [
    (["--jobs", "0"], r"argument --jobs: 0 is below 1"),
    (["--rows-from", "missing.json"], r"--rows-from 'missing\.json' is not a file: give the "
                                      r"table of an earlier reduction"),
    (["--reduce-only", "--out", "missing.h5"], r"--out 'missing\.h5' does not exist: give the "
                                               r"results file.*--rows-from a table"),
    (["--only", "cheap_L80"], r"--only cheap_L80 matches no study: give a study prefix "
                              r"\(ref_quick, cheap_quick, .*\) or a study name"),
    (["--reduce-only", "--rows-from", "bad.json"], r"--rows-from 'bad\.json' is not JSON"),
    (["--reduce-only", "--rows-from", "list.json"], r"--rows-from 'list\.json' has no "
                                                    r"'studies' table"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[m[:20] for _, m in BAD])
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str, tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "list.json").write_text("[1, 2]")
    try:
        code = main(["calibrate", *args])
    except SystemExit as exc:  # argparse's errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert not (tmp_path / "wetgran-error-model.json").exists()


def test_the_shipped_model_is_refused_unless_named(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """The API refuses the shipped file without ``allow_shipped`` (before anything is
    reduced); ``wetgran calibrate --model-out`` naming it writes it."""
    data = tmp_path / "data"
    data.mkdir()
    monkeypatch.setattr(shipped_module, "data_dir", lambda: data)
    shipped = data / "error_model.json"
    shipped.write_text("the shipped model\n")
    with pytest.raises(ValueError, match=r"'.*error_model\.json' is the error model shipped "
                                         r"with wetgran, which is written only when named "
                                         r"with --model-out"):
        calibrate(tmp_path / "none.h5", shipped, reduce_only=True, rows_from=TABLE)
    with pytest.raises(ValueError, match="shipped with wetgran"):
        write_error_model({"format": "x"}, shipped)
    assert shipped.read_text() == "the shipped model\n"
    argv = _stored(tmp_path)
    argv[argv.index("--model-out") + 1] = str(shipped)
    assert main(argv) == 0
    assert load_error_model(shipped).measured


@pytest.mark.parametrize("name", ["error_model_3d.json", "error_model_mu0.1.json"],
                         ids=["3d", "mu0.1 (none shipped yet)"])
def test_the_model_out_never_writes_the_shipped_model_of_another_scene(
        name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The calibration studies make a model of the disks: ``--model-out`` naming the file
    of another scene in the package data (shipped, or to be) is refused in one line, exit
    2, the file as it was."""
    data = tmp_path / "data"
    data.mkdir()
    monkeypatch.setattr(shipped_module, "data_dir", lambda: data)
    if name == "error_model_3d.json":
        (data / name).write_text("the shipped spheres\n")
    argv = _stored(tmp_path)
    argv[argv.index("--model-out") + 1] = str(data / name)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    scene = name.removeprefix("error_model_").removesuffix(".json")
    assert re.search(rf"'.*{re.escape(name)}' is the error model shipped with wetgran, of "
                     rf"scene {re.escape(scene)}, which the calibration of the paper's disks "
                     r"never writes: write another file", err), err
    assert sorted(p.name for p in data.iterdir()) == (
        [name] if name == "error_model_3d.json" else [])
    assert name != "error_model_3d.json" or (data / name).read_text() == "the shipped spheres\n"
    assert not (tmp_path / "table.json").exists()


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "the shipped model is written only when named with --model-out" in out


def test_the_default_model_out_is_not_the_shipped_model() -> None:
    assert not is_shipped(Path("wetgran-error-model.json"))
    assert is_shipped(shipped_error_model())


# ----------------------------------------------------------- at one state point


NEW = (0.79, 0.02)
"""A point of no calibration."""


def _point_rows(phi: float, eps: float) -> dict[str, dict[str, Any]]:
    """Rows of the point studies: the reference 0.1 +- 1 %, default +3 %, L 40 +5 %."""
    sy = {"ref_quick": 0.100, "default_quick": 0.103, "ref_L40": 0.105}
    return {s.name: _row(s, sy[s.prefix], 0.001)
            for s in point_studies(phi, eps, ("default",), finite_size=True)}


def test_a_point_of_the_calibration_gives_the_entries_of_the_calibration() -> None:
    """At phi 0.8, eps 0.1 the stored rows of the point's studies add back the entries
    the full calibration made there (removed from the base first)."""
    phi, eps = 0.8, 0.1
    table = table_rows(TABLE)
    names = [s.name for s in point_studies(phi, eps, ("default",), finite_size=True)]
    rows = {n: table.get(n) for n in [*names, f"default_L40_{phi:g}_{eps:g}"]}
    shipped = json.loads(shipped_error_model().read_text())

    def here(e: Mapping[str, Any]) -> bool:
        return (e["phi"], e["eps"]) == (phi, eps)

    base = json.loads(json.dumps(shipped))
    for m in base["models"]:
        m["bias"] = [e for e in m["bias"] if not here(e)]
    base["finite_size"] = [e for e in base["finite_size"] if not here(e)]
    doc, added = add_point(base, rows, phi, eps, "test")
    assert added == ["model default", "model gear", "finite size (default, L 20 against L 40)"]
    for name in ("default", "gear"):
        got = next(m for m in doc["models"] if m["name"] == name)["bias"]
        want = next(m for m in shipped["models"] if m["name"] == name)["bias"]
        assert [e for e in got if here(e)] == [e for e in want if here(e)]
    assert [e for e in doc["finite_size"] if here(e)] == \
        [e for e in shipped["finite_size"] if here(e)]


def test_add_point_measures_the_terms_at_a_new_point_and_replaces_its_entries() -> None:
    shipped = json.loads(shipped_error_model().read_text())
    doc, added = add_point(shipped, _point_rows(*NEW), *NEW, "wetgran calibrate --phi 0.79")
    doc, _ = add_point(doc, _point_rows(*NEW), *NEW, "again")  # replaced, not doubled
    em = ErrorModel.from_dict(doc)
    default = next(m for m in em.models if m.name == "default")
    assert sum(e.at(*NEW, 20.0) for e in default.bias) == 1
    term = em.model_term(default, *NEW, 20.0)
    assert term.status == "measured" and term.bias == pytest.approx(0.03)
    finite = em.finite_size_term(*NEW, 20.0)
    assert finite is not None and finite.status == "measured"
    assert finite.bias == pytest.approx(0.100 / 0.105 - 1)
    assert sum(e.at(*NEW, 20.0) for e in em.finite_size) == 1
    assert doc["source"].endswith("; again: model default, model gear, finite size (gear, "
                                  "L 20 against L 40)")
    assert len(doc["models"]) == len(shipped["models"])


def test_the_converged_term_is_measured_at_a_new_point_and_replaces_its_entry() -> None:
    """With the converged model's stand-in (``stiff_quick``, 0.098 against the
    reference's 0.100) the reference's distance from converged is measured at the point:
    one entry, -2 %, and the plan's model term there is measured (it was interpolated)."""
    sy = {"ref_quick": 0.100, "default_quick": 0.103, "stiff_quick": 0.098}
    rows = {st.name: _row(st, sy[st.prefix], 0.001)
            for st in point_studies(*NEW, ("default",), converged=True)}
    shipped = json.loads(shipped_error_model().read_text())
    before = ErrorModel.from_dict(shipped)
    assert before.reference_status(*NEW, 20.0) == "interpolated"
    doc, added = add_point(shipped, rows, *NEW, "test")
    doc, added = add_point(doc, rows, *NEW, "again")  # replaced, not doubled
    assert added[0] == "the reference against a converged model"
    points = doc["reference"]["converged"]["points"]
    here = [e for e in points if (e["phi"], e["eps"]) == NEW]
    assert len(here) == 1 and here[0]["value"] == pytest.approx(-0.02)
    assert len(points) == len(shipped["reference"]["converged"]["points"]) + 1
    em = ErrorModel.from_dict(doc)
    assert em.reference_status(*NEW, 20.0) == "measured"
    p = plan(NEW, 0.1, error_model=em)
    assert p.terms["model"].status == "measured"
    own = em.model_term(p.contact, *NEW, 20.0)
    assert own is not None and own.status == "measured"
    assert p.terms["model"].value == pytest.approx(
        math.hypot(own.value, -0.02, here[0]["noise"]), rel=1e-12)


def test_a_converged_term_needs_an_error_model_with_points() -> None:
    rows = {st.name: _row(st, 0.1, 0.001)
            for st in point_studies(*NEW, ("default",), converged=True)}
    base = json.loads(shipped_error_model().read_text())
    base["reference"]["converged"] = {"value": 0.0, "noise": 0.01, "measured": False}
    with pytest.raises(ValueError, match=r"keeps the reference's distance from a converged "
                                         r"model as one number, not per point"):
        add_point(base, rows, *NEW, "test")


def test_a_point_without_a_reference_sigma_y_adds_nothing() -> None:
    rows = _point_rows(*NEW)
    ref = f"ref_quick_{NEW[0]:g}_{NEW[1]:g}"
    rows[ref] = {**rows[ref], "sigma_y": None, "flags": ["no_plateau: Sxy"]}
    with pytest.raises(ValueError, match=r"nothing to calibrate at phi 0\.79, eps 0\.02: the "
                                         r"reference has no sigma_y there \(flags no_plateau"):
        add_point(json.loads(shipped_error_model().read_text()), rows, *NEW, "test")


def test_calibrate_point_starts_from_the_shipped_model_then_adds_to_its_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The first point goes into a copy of the shipped model, the second into that file;
    the target mode reads the file.  (The studies' rows stand in for stored runs.)"""
    def rows(s: Study, runs: object) -> dict[str, Any]:
        return _point_rows(s.phi, s.eps)[s.name]

    monkeypatch.setattr(point, "reduce_study", rows)
    mine = tmp_path / "mine.json"
    before = shipped_error_model().read_bytes()
    calibrate_point(*NEW, tmp_path / "runs.h5", mine, finite_size=True, reduce_only=True)
    em, added = calibrate_point(0.79, 0.03, tmp_path / "runs.h5", mine, reduce_only=True)
    assert added == ["model default", "model gear"]
    em = load_error_model(mine)
    default = next(m for m in em.models if m.name == "default")
    assert em.model_term(default, *NEW, 20.0).status == "measured"
    assert em.model_term(default, 0.79, 0.03, 20.0).status == "measured"
    assert shipped_error_model().read_bytes() == before


POINT_BAD = [
    (["--phi", "0.75"], r"--eps, --save-error-model missing: the calibration at one state "
                        r"point takes --phi P --eps E --save-error-model FILE"),
    (["--phi", "0.75", "--eps", "0.02", "--save-error-model", "m.json", "--rows-from", "t"],
     r"--rows-from is not taken with --phi/--eps .*: leave it out"),
    (["--phi", "0.75", "--eps", "0.02", "--save-error-model", "m.json", "--models", "soft7"],
     r"--models soft7: not a calibrated contact model; choose from soft, default"),
    (["--phi", "0.9", "--eps", "0.02", "--save-error-model", "m.json"],
     r"phi = 0\.9 is outside \(0, 0\.84\)"),
    (["--phi", "0.75", "--eps", "0.02", "--save-error-model", "SHIPPED"],
     r"--save-error-model '.*error_model\.json' is an error model shipped with wetgran, "
     r"which a calibration at one point never changes: name another FILE \(a new one starts "
     r"from the shipped model of its scene\)$"),
    (["--dimension", "3", "--phi", "0.62", "--eps", "0.05", "--save-error-model",
      "SHIPPED_3D"],
     r"--save-error-model '.*error_model_3d\.json' is an error model shipped with wetgran, "
     r"which a calibration at one point never changes"),
    (["--phi", "0.75", "--eps", "0.02", "--save-error-model", "m.json"],
     r"nothing to calibrate at phi 0\.75, eps 0\.02: .*\(its runs are not stored\)"),
    (["--phi", "0.75", "--eps", "0.02", "--save-error-model", "bad.json"],
     r"error model 'bad\.json' is not valid JSON"),
]


@pytest.mark.parametrize(("args", "message"), POINT_BAD, ids=[m[:24] for _, m in POINT_BAD])
def test_bad_input_at_a_point_is_one_line_and_exit_2(
        args: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.json").write_text("{not json")
    before = _shipped_bytes()
    files = {"SHIPPED": str(shipped_error_model()),
             "SHIPPED_3D": str(shipped_error_model(SPHERES))}
    args = [files.get(a, a) for a in args]
    # --reduce-only: a check that failed to refuse would reduce, never run
    assert main(["calibrate", *args, "--reduce-only"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert not (tmp_path / "m.json").exists()
    assert _shipped_bytes() == before


# ------------------------------------- the cost of calibrating a point, in the dry run

GRID = ((0.7, 0.74, 0.78, 0.8, 0.82), (0.01, 0.05, 0.1))
"""The points of the shipped calibration's grid (phi by eps)."""
MEASURED = [(phi, eps) for phi in GRID[0] for eps in GRID[1] if (phi, eps) != (0.74, 0.1)]
"""The grid points whose model and finite-size terms are both measured (phi 0.74, eps 0.1
has an estimated finite-size term: next to the banding boundary, not interpolated)."""


def _dry_run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main([*args, "--dry-run"])
    out, err = capsys.readouterr()
    return code, out, err


def _expected_cost(phi: float, eps: float, em: ErrorModel, finite_size: bool,
                   converged: bool = True) -> float:
    """The calibration's CPU seconds from its study definitions: per study, seeds x the
    error model's cost per atom-step of its model x disks x the steps of its ladder (the
    converged model's stand-in, of no model of the error model, at the largest cost per
    atom-step of the Verlet models)."""
    cost = {m.name: m.cpu_per_atom_step for m in em.models}
    cost["stiff"] = max(m.cpu_per_atom_step for m in em.models if m.integrator == "verlet")
    total = 0.0
    for s in point_studies(phi, eps, ("default",), finite_size=finite_size,
                           converged=converged):
        mp, integ = s.model.model_params(), s.model.integration()
        disks = n_particles(phi, s.length, mp.size_ratio, mp.mean_diameter)
        steps = sum(s.ladder.steps_at(r, integ.dt_at(r)) for r in s.ladder.rates)
        total += s.seeds * cost[s.model.name] * disks * steps
    return total


@pytest.mark.parametrize("phi, eps", [(0.72, 0.01), (0.79, 0.04)])
def test_the_calibration_cost_is_the_sum_over_the_point_studies(
        phi: float, eps: float, capsys: pytest.CaptureFixture[str]) -> None:
    em = load_error_model()
    expected = _expected_cost(phi, eps, em, finite_size=True)
    offer = calibration_offer(plan((phi, eps), 0.1, error_model=em), em, None, "mine.json")
    assert offer is not None
    assert offer.cpu_seconds == pytest.approx(expected, rel=1e-12)
    assert [s["seeds"] for s in offer.studies] == [12, 8, 3, 8]

    args = ("measure", "--phi", f"{phi:g}", "--eps", f"{eps:g}", "--target-error", "0.1")
    code, out, _ = _dry_run(capsys, *args, "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["calibration"]["cpu_seconds"] == pytest.approx(expected, rel=1e-12)
    assert doc["calibration"]["unmeasured"] == {"model": "interpolated",
                                                "finite_size": "interpolated",
                                                "converged": "interpolated"}
    code, out, _ = _dry_run(capsys, *args)
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith(f"calibrating phi {phi:g}"))
    assert f": {expected / 3600:.3g} CPU-h (" in line
    assert f"the plan's first round: {doc['cost']['cpu_hours']:.3g} CPU-h" in line


@pytest.mark.parametrize("phi, eps", MEASURED)
@pytest.mark.parametrize("target", ["0.05", "0.1"])
def test_nothing_is_offered_where_the_terms_are_measured(
        phi: float, eps: float, target: str, capsys: pytest.CaptureFixture[str]) -> None:
    args = ("measure", "--phi", f"{phi:g}", "--eps", f"{eps:g}", "--target-error", target)
    _, text, _ = _dry_run(capsys, *args)
    _, doc, _ = _dry_run(capsys, *args, "--json")
    assert "calibrat" not in text and "calibration" not in doc


def test_an_interpolated_point_offers_its_command(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _dry_run(capsys, "measure", "--phi", "0.72", "--eps", "0.01",
                            "--target-error", "0.1")
    assert code == 0
    assert ("\n  wetgran calibrate --phi 0.72 --eps 0.01 --finite-size --converged "
            "--save-error-model wetgran-error-model.json\n") in out
    # a file of the user's own: the command adds the point to it
    mine = tmp_path / "mine.json"
    mine.write_text(shipped_error_model().read_text())
    code, out, _ = _dry_run(capsys, "measure", "--phi", "0.72", "--eps", "0.01",
                            "--target-error", "0.1", "--error-model", str(mine))
    assert f"--finite-size --converged --save-error-model {mine}\n" in out


def test_a_refused_target_offers_the_calibration(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _dry_run(capsys, "measure", "--phi", "0.74", "--eps", "0.1",
                              "--target-error", "0.1", "--json")
    assert code == 2 and err.count("\n") == 1 and "is unreachable" in err
    doc = json.loads(out)
    assert doc["refused"] in err
    # next to the banding boundary (the row eps 0.1 bands up to phi 0.74) the
    # finite-size term, not measured at this grid point, is not interpolated
    assert doc["calibration"]["unmeasured"] == {"finite_size": "estimated"}
    assert doc["calibration"]["cpu_seconds"] == pytest.approx(
        _expected_cost(0.74, 0.1, load_error_model(), finite_size=True, converged=False),
        rel=1e-12)


@pytest.mark.parametrize("target, refused", [("0.05", [(0.79, 0.02), (0.79, 0.04),
                                                       (0.81, 0.02), (0.81, 0.04)]),
                                             ("0.1", [])])
def test_a_sweep_offers_the_calibration_of_every_point(
        target: str, refused: list[tuple[float, float]],
        capsys: pytest.CaptureFixture[str]) -> None:
    em = load_error_model()
    args = ("sweep", "--phi", "0.79,0.81", "--eps", "0.02,0.04", "--target-error", target)
    code, out, err = _dry_run(capsys, *args, "--json")
    assert code == (2 if refused else 0), err
    docs = json.loads(out)["plans"]
    points = [(0.79, 0.02), (0.79, 0.04), (0.81, 0.02), (0.81, 0.04)]
    for (phi, eps), d in zip(points, docs, strict=True):
        assert ("refused" in d) == ((phi, eps) in refused)
        cal = d["calibration"]
        assert cal["command"] == (f"wetgran calibrate --phi {phi:g} --eps {eps:g} "
                                  "--finite-size --converged --save-error-model "
                                  "wetgran-error-model.json")
        assert cal["cpu_seconds"] == pytest.approx(_expected_cost(phi, eps, em, True),
                                                   rel=1e-12)
    code, out, _ = _dry_run(capsys, *args)
    assert out.count("\n  wetgran calibrate --phi ") == len(points)


def test_a_model_the_error_model_cannot_price_leaves_the_cost_unknown(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = json.loads(shipped_error_model().read_text())
    doc["models"] = [m for m in doc["models"] if m["integrator"] != "verlet"]
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps(doc))
    args = ("measure", "--phi", "0.72", "--eps", "0.01", "--target-error", "0.1",
            "--error-model", str(mine))
    code, out, _ = _dry_run(capsys, *args, "--json")
    assert code == 0
    cal = json.loads(out)["calibration"]
    assert cal["cpu_seconds"] is None
    assert [s["cpu_seconds"] is None for s in cal["studies"]] == [False, True, False, True]
    code, out, _ = _dry_run(capsys, *args)
    assert ("CPU time unknown (the error model has no contact model of the integrator of "
            "default, stiff to price it)") in out


# ------------------------------------------------------------ the finite-size extrapolation


def test_the_extrapolation_in_one_over_l_recovers_a_line() -> None:
    from wetgran.calibration.reduction import extrapolate_length

    lengths = (20.0, 40.0, 80.0)
    fit = extrapolate_length(lengths, [0.25 - 2.0 / L for L in lengths], [0.002] * 3)
    assert fit.sigma_inf == pytest.approx(0.25, rel=1e-12)
    assert fit.slope == pytest.approx(-2.0, rel=1e-10)
    assert fit.chi2_dof == pytest.approx(0.0, abs=1e-12)
    # the bias of each length against the extrapolation is the line's
    for L in lengths:
        assert fit.bias(L)[0] == pytest.approx((0.25 - 2.0 / L) / 0.25 - 1, rel=1e-10)


def test_the_extrapolation_error_is_that_of_two_points() -> None:
    # through two points the line is exact: sigma_inf = (y1 x2 - y2 x1) / (x2 - x1)
    # with x = 1/L, its error the linear propagation of the two errors
    from wetgran.calibration.reduction import extrapolate_length

    (l1, y1, e1), (l2, y2, e2) = (20.0, 0.20, 0.003), (40.0, 0.23, 0.002)
    fit = extrapolate_length([l1, l2], [y1, y2], [e1, e2])
    x1, x2 = 1 / l1, 1 / l2
    assert fit.sigma_inf == pytest.approx((y1 * x2 - y2 * x1) / (x2 - x1), rel=1e-12)
    err = math.hypot(e1 * x2, e2 * x1) / abs(x2 - x1)
    assert fit.sigma_inf_err == pytest.approx(err, rel=1e-10)
    assert math.isnan(fit.chi2_dof)
    # the bias of L 20 against infinity, by a finite difference of its two inputs
    value, noise = fit.bias(l1)
    assert value == pytest.approx(y1 / fit.sigma_inf - 1, rel=1e-10)
    h = 1e-7

    def bias_of(a: float, b: float) -> float:
        return extrapolate_length([l1, l2], [a, b], [e1, e2]).bias(l1)[0]

    grad = ((bias_of(y1 + h, y2) - value) / h, (bias_of(y1, y2 + h) - value) / h)
    assert noise == pytest.approx(math.hypot(grad[0] * e1, grad[1] * e2), rel=1e-4)


@pytest.mark.parametrize(("lengths", "errs", "match"), [
    ((20.0, 20.0), (0.01, 0.01), r"lengths = \[20\.0, 20\.0\]: .* two or more distinct"),
    ((20.0, 40.0), (0.01, 0.0), r"sigma_y_err = \[0\.01, 0\.0\]: .* positive error"),
])
def test_the_extrapolation_refuses_what_it_cannot_fit(lengths: tuple[float, ...],
                                                       errs: tuple[float, ...],
                                                       match: str) -> None:
    from wetgran.calibration.reduction import extrapolate_length

    with pytest.raises(ValueError, match=match):
        extrapolate_length(lengths, [0.2] * len(lengths), errs)


# ------------------------------------------------- the calibration of another scene


def _scene_rows(phi: float, eps: float, scene: Scene) -> dict[str, dict[str, Any]]:
    """Rows of the point studies of ``scene``: the reference 0.1 +- 1 %, default +3 %,
    the box of 2 L +5 %, the converged stand-in -1 %."""
    sy = {"ref_quick": 0.100, "default_quick": 0.103, "stiff_quick": 0.099}
    return {s.name: _row(s, sy.get(s.prefix, 0.105), 0.001)
            for s in point_studies(phi, eps, ("default",), finite_size=True, converged=True,
                                   scene=scene)}


@pytest.mark.parametrize(("scene", "reference", "length", "n"),
                         [(SPHERES, ("gear", 0.001), 8.0, 524),
                          (FRICTION, ("verlet", 0.0005), 20.0, 396)], ids=["3d", "mu0.5"])
def test_the_point_studies_of_a_scene_are_of_its_reference_and_box(
        scene: Scene, reference: tuple[str, float], length: float, n: int) -> None:
    """Spheres: Gear dt 0.001 C 300 in the cube of L 8 (524 spheres at phi 0.58) against
    L 16; frictional disks: Verlet dt 0.0005 C 300 (Gear has no rotations), L 20."""
    phi = 0.58 if scene.dimension == 3 else 0.8
    got = point_studies(phi, 0.05, ("default",), finite_size=True, converged=True,
                        scene=scene)
    ref = got[0]
    assert (ref.prefix, ref.model.integrator, ref.model.dt) == ("ref_quick", *reference)
    assert [s.prefix for s in got] == ["ref_quick", "default_quick", f"ref_L{2 * length:g}",
                                       "stiff_quick"]
    assert [s.length for s in got] == [length, length, 2 * length, length]
    for s in got:
        run = s.runs()[0]
        assert Scene(run.model.dimension, run.model.friction, run.model.restitution) == scene
        assert not scene.granular or run.integration.integrator == "verlet"
    assert ref.runs()[0].n_particles == n


@pytest.mark.parametrize("scene", [SPHERES, FRICTION], ids=lambda s: s.name)
def test_a_new_file_of_a_scene_starts_empty_and_the_target_mode_plans_with_it(
        scene: Scene, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A new file of a scene wetgran ships no model of (here the package data holds
    none) holds nothing of the shipped disks: its scene, its reference, the entries of
    its point (models, finite size, converged, the reference's seed scatter) and the
    reference ladder as the planner's first rungs; the target mode plans with it in that
    scene."""
    monkeypatch.setattr(shipped_module, "data_dir", lambda: tmp_path / "no-data")
    phi = 0.58 if scene.dimension == 3 else 0.8
    monkeypatch.setattr(point, "reduce_study",
                        lambda s, runs: _scene_rows(phi, 0.05, scene)[s.name])
    mine = tmp_path / "mine.json"
    em, added = calibrate_point(phi, 0.05, tmp_path / "runs.h5", mine, finite_size=True,
                                converged=True, reduce_only=True, scene=scene)
    ref = point.scene_reference(scene)
    assert added == ["the reference against a converged model", "model default",
                     f"model {ref.name}",
                     f"finite size ({ref.name}, L {em.default_length:g} against "
                     f"L {2 * em.default_length:g})", "the reference's seed scatter"]
    doc = json.loads(mine.read_text())
    assert Scene.from_json(doc["scene"]) == scene == load_error_model(mine).scene
    assert (doc["reference"]["integrator"], doc["reference"]["dt"]) == (ref.integrator, ref.dt)
    assert [m["name"] for m in doc["models"]] == ["default", ref.name]
    entries = [*(e for m in doc["models"] for e in m["bias"]), *doc["finite_size"],
               *doc["seed_scatter"], *doc["reference"]["converged"]["points"]]
    assert {(e["phi"], e["eps"], e["length"]) for e in entries} == {(phi, 0.05,
                                                                     em.default_length)}
    assert doc["seed_scatter"][0]["rel_sd"] == pytest.approx(0.01 * math.sqrt(12))
    assert (em.ladder.strain_min, em.ladder.transient) == em.reference_ladder == (2.0, 0.5)
    assert doc["ladder_bias"] == []
    calibrate_point(phi, 0.05, tmp_path / "runs.h5", mine, finite_size=True, converged=True,
                    reduce_only=True, scene=scene)  # the file's own scene: replaced, not doubled
    again = json.loads(mine.read_text())
    assert {k: again[k] for k in ("models", "finite_size", "seed_scatter", "reference")} == \
        {k: doc[k] for k in ("models", "finite_size", "seed_scatter", "reference")}
    p = plan((phi, 0.05), 0.1, error_model=load_error_model(mine), scene=scene)
    run = p.run_params(1)
    assert (run.model.dimension, run.model.friction) == (scene.dimension, scene.friction)
    assert p.length == em.default_length == (8.0 if scene.dimension == 3 else 20.0)
    assert p.terms["model"].status == p.terms["finite_size"].status == "measured"


def _at(entries: Any) -> set[tuple[float, float, float]]:
    """The points (phi, eps, length) of error-model entries."""
    return {(e["phi"], e["eps"], e["length"]) for e in entries}


def test_a_new_file_of_spheres_starts_from_their_shipped_model(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A new file of spheres is a copy of ``wetgran/data/error_model_3d.json`` with the
    point added: every shipped entry is in it (the model terms at phi 0.62, the finite
    size at 0.62/0.05, the seed scatter, its ``source``), the new point's beside them;
    the shipped file is unchanged."""
    monkeypatch.setattr(point, "reduce_study",
                        lambda s, runs: _scene_rows(*POINT_3D, SPHERES)[s.name])
    before = _shipped_bytes()
    base = json.loads(shipped_error_model(SPHERES).read_text())
    mine = tmp_path / "mine.json"
    em, _ = calibrate_point(*POINT_3D, tmp_path / "runs.h5", mine, finite_size=True,
                            reduce_only=True, scene=SPHERES)
    doc = json.loads(mine.read_text())
    new = (*POINT_3D, 8.0)
    assert doc["source"].startswith(base["source"] + "; wetgran calibrate --dimension 3 ")
    assert doc["reference"] == base["reference"] and doc["ladder"] == base["ladder"]
    models = {m["name"]: m for m in doc["models"]}
    assert set(models) == {m["name"] for m in base["models"]}
    for m in base["models"]:
        assert _at(models[m["name"]]["bias"]) == _at(m["bias"]) | {new}
    assert _at(doc["finite_size"]) == _at(base["finite_size"]) | {new}
    assert _at(doc["seed_scatter"]) == _at(base["seed_scatter"]) | {new}
    default = next(m for m in em.models if m.name == "default")
    for at in ((0.62, 0.01), (0.62, 0.05), (0.62, 0.1), POINT_3D):
        assert em.model_term(default, *at, 8.0).status == "measured"
    assert _shipped_bytes() == before


@pytest.mark.parametrize(("file_scene", "point_scene"),
                         [(None, SPHERES), (SPHERES, None), (SPHERES, FRICTION)],
                         ids=["3d point, 2d file", "2d point, 3d file", "mu0.5 point, 3d file"])
def test_a_point_of_another_scene_is_refused_before_any_run(
        file_scene: Scene | None, point_scene: Scene | None, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    def ran(*args: object) -> None:
        raise AssertionError("a refused calibration ran")

    monkeypatch.setattr(point, "run_study", ran)
    doc = json.loads(shipped_error_model().read_text())
    if file_scene is not None:
        doc["scene"] = file_scene.to_json()
    mine = tmp_path / "mine.json"
    mine.write_text(json.dumps(doc))
    have, want = file_scene or Scene(), point_scene or Scene()
    with pytest.raises(ValueError, match=rf"the error model '.*mine\.json' is of scene "
                                         rf"{have.name} \(.*\): a point of scene {want.name} "
                                         rf"\(.*\) cannot be added to it; give another "
                                         r"--save-error-model FILE"):
        calibrate_point(0.58, 0.05, tmp_path / "runs.h5", mine, scene=want)
    assert json.loads(mine.read_text()) == doc


def test_calibrate_takes_the_scene_and_refuses_a_file_of_another(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``wetgran calibrate --dimension 3`` adds spheres to a new file, a copy of the
    shipped spheres' model (one line naming its scene, its models, its finite-size
    entries: the shipped one and the point's), and refuses a file of disks with one
    line, exit 2."""
    monkeypatch.setattr(point, "reduce_study",
                        lambda s, runs: _scene_rows(*POINT_3D, SPHERES)[s.name])
    monkeypatch.chdir(tmp_path)
    common = ["calibrate", "--dimension", "3", "--phi", "0.58", "--eps", "0.05",
              "--finite-size", "--converged", "--reduce-only", "--save-error-model"]
    assert main([*common, "s.json"]) == 0
    out = capsys.readouterr().out
    shipped = load_error_model(scene=SPHERES)
    assert (f"error model: s.json (scene 3d, {len(shipped.models)} models, "
            f"{len(shipped.finite_size) + 1} finite-size entries)") in out
    (tmp_path / "d.json").write_bytes(shipped_error_model().read_bytes())
    assert main([*common, "d.json"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is of scene 2d" in err


def test_the_length_of_a_calibration_names_its_boxes() -> None:
    """``--length 10`` for spheres: every study at L 10, the finite-size one at L 20."""
    got = point_studies(*POINT_3D, finite_size=True, scene=SPHERES, length=10.0)
    assert [(s.prefix, s.length) for s in got] == [("ref_quick", 10.0),
                                                   ("default_quick", 10.0), ("ref_L20", 20.0)]

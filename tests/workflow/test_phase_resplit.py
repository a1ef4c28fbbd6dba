"""Tests of 'wetgran export' with a phase-diagram JSON as a source and --error-model.

No LAMMPS: the published document ``docs/data/phase_diagram.json`` (made with the
shipped error model), small edits of the shipped error model in ``tmp_path`` and a
results file written directly with :class:`wetgran.storage.ResultsFile` (a point
taken from the document, with stored run parameters but no runs computed).
"""

from __future__ import annotations

import copy
import json
import math
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from wetgran import cli
from wetgran.params import ModelParams, RunParams, SystemParams, preset
from wetgran.phase_data import (
    FORMAT,
    _tree_of,
    build_document,
    error_model_record,
    replan,
    resplit,
    unmeasured_banding,
)
from wetgran.phase_data.common import document_path
from wetgran.scene import Scene
from wetgran.storage import ResultsFile
from wetgran.target import TERMS, load_error_model

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
DOC = DATA / "phase_diagram_2026-12-16.json"
SHIPPED = DATA / "error_model_2026-12-16.json"
"""A frozen copy of the published phase diagram of 2026-12-16 and of the error model it
was made with (the tests below are about its points: the soft-model grid)."""
LIVE_DOC = ROOT / "docs" / "data" / "phase_diagram.json"
"""The published document of today, made with the package's error model."""
KEY = "phi0.78_eps0.05_L20"
"""The point whose soft-model bias the tests 'measure' (phi 0.78, eps 0.05, L 20)."""
BIAS, NOISE = 0.02, 0.01
"""Its bias and noise: a bound of 3 %, below the model's largest, so the estimated
terms of the other points keep their values."""


def _quad(*values: float) -> float:
    return math.sqrt(sum(v * v for v in values))


def _rel(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


@pytest.fixture(scope="module")
def published() -> dict[str, Any]:
    return json.loads(DOC.read_text())


def _points(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {p["key"]: p for p in doc["points"]}


@pytest.fixture(autouse=True)
def _frozen_package_model(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """The frozen document's points were planned with the package's error model of
    2026-12-16 (their commands name none): for them, "the package's model" is the
    frozen copy; the test of today's document (its parameter ``model`` is ``"package"``)
    uses the real one."""
    callspec = getattr(request.node, "callspec", None)
    if callspec is not None and callspec.params.get("model") == "package":
        return
    from wetgran import target

    real = target.load_error_model

    def frozen(path: str | Path | None = None, scene: Scene | None = None) -> Any:
        return real(SHIPPED if path is None else path, scene)

    monkeypatch.setattr(target, "load_error_model", frozen)


def _model_with(tmp_path: Path, converged: str = "as shipped",
                edit: Any = None) -> Path:
    """The shipped error model with a measured soft-model bias at ``KEY``."""
    data = json.loads(SHIPPED.read_text())
    soft = next(m for m in data["models"] if m["name"] == "soft")
    soft["bias"].append({"phi": 0.78, "eps": 0.05, "length": 20.0, "value": BIAS,
                         "noise": NOISE, "seeds": 16, "measured": True})
    if converged == "measured":
        data["reference"]["converged"]["measured"] = True
    elif converged == "none":
        del data["reference"]["converged"]
    if edit is not None:
        edit(data)
    data["source"] = f"test: soft measured at {KEY} (converged {converged})"
    path = tmp_path / "em_new.json"
    path.write_text(json.dumps(data))
    return path


# ----------------------------------------------------------- the key consistency test


@pytest.mark.parametrize(("source", "model"), [(DOC, str(SHIPPED)), (LIVE_DOC, "package")],
                         ids=["frozen", "package"])
def test_shipped_model_reproduces_every_stored_term(source: Path, model: str, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """Each document was made with its error model (the frozen one, and today's
    published one with the package's): re-evaluating it with that model gives back
    every term, sum and error (to 1e-12 relative; in fact exactly)."""
    published = json.loads(source.read_text())
    out = tmp_path / "x.json"
    assert cli.main(["export", str(source), "--error-model", model, "--out", str(out)]) == 0
    evaluable = [p for p in published["points"]
                 if p.get("target") and p["sigma_y"] is not None
                 and all(p["target"]["split"][t]["value"] is not None
                         for t in ("statistics", "extrapolation"))]
    n_left = len(published["points"]) - len(evaluable)
    assert (f"systematic terms re-evaluated at {len(evaluable)} target point(s), "
            f"{n_left} left") in capsys.readouterr().out
    doc = json.loads(out.read_text())
    old, new = _points(published), _points(doc)
    assert list(new) == list(old)
    redone = 0
    for key, p in old.items():
        q = new[key]
        t, u = p["target"], q["target"]
        for term in TERMS:
            a, b = t["split"][term], u["split"][term]
            assert (a["status"], a["measured"], a["source"]) == \
                (b["status"], b["measured"], b["source"]), (key, term)
            assert (a["value"] is None) == (b["value"] is None), (key, term)
            if a["value"] is not None:
                assert _rel(a["value"], b["value"]), (key, term)
        for name in ("counted", "systematic", "total"):
            assert (t[name] is None and u[name] is None) or _rel(t[name], u[name]), (key, name)
        assert u["met"] == t["met"] and u["flags"] == t["flags"]
        for name in ("sigma_y", "sigma_y_err", "sigma_y_stat_err", "sigma_y_sys_err",
                     "sigma_y_total_err"):
            assert (p[name] is None and q[name] is None) or _rel(p[name], q[name]), (key, name)
        if "resplit" in u:
            redone += 1
            last = (t.get("resplit") or {}).get("error_model", {}).get("sha256")
            if last == u["resplit"]["error_model"]["sha256"]:
                assert u == t  # re-evaluated by this model before: left as it is
            else:
                assert u["split_before"] == t["split"]
                assert "unchanged" in u["resplit"]["sigma_y_err"]
    assert redone == len(evaluable) == sum(p["sigma_y"] is not None for p in old.values())
    em = doc["error_model"]
    assert em["path"] == (document_path(SHIPPED) if model != "package"
                          else "wetgran/data/error_model.json")
    shipped = load_error_model(SHIPPED if model != "package" else None)
    assert em["source"] == shipped.source and len(em["sha256"]) == 64
    assert em["sigma_y_err_changed"] == []
    assert len(em["not_re_evaluated"]) == len(published["points"]) - len(evaluable)
    assert all(why.startswith(("no sigma_y", "its statistics or extrapolation term is null"))
               for why in em["not_re_evaluated"].values())
    assert doc["fits"]["eq7"]["params"] == published["fits"]["eq7"]["params"]


# ------------------------------------------------------------- a newly measured bias


@pytest.mark.parametrize(("converged", "status"),
                         [("none", "measured"), ("measured", "measured"),
                          ("as shipped", "estimated")])
def test_measured_bias_becomes_the_model_term(converged: str, status: str, tmp_path: Path,
                                              published: dict[str, Any]) -> None:
    model = _model_with(tmp_path, converged)
    doc = build_document([DOC], error_model=model)
    old, new = _points(published)[KEY], _points(doc)[KEY]
    split = new["target"]["split"]
    conv = json.loads(SHIPPED.read_text())["reference"]["converged"]
    expected = (math.hypot(BIAS, NOISE) if converged == "none"
                else _quad(BIAS, NOISE, conv["value"], conv["noise"]))
    assert split["model"]["status"] == status and split["model"]["measured"] == \
        (status == "measured")
    assert _rel(split["model"]["value"], expected)
    assert "measured at phi 0.78, eps 0.05, L 20, 16 seeds" in split["model"]["source"]
    assert old["target"]["split"]["model"]["status"] == "estimated"
    # statistics and extrapolation as measured; report mode: sigma_y_err unchanged
    for term in ("statistics", "extrapolation"):
        assert split[term] == old["target"]["split"][term]
    assert new["target"]["systematics"] == "report"
    assert new["sigma_y_err"] == old["sigma_y_err"]
    assert new["sigma_y_stat_err"] == old["sigma_y_stat_err"]
    assert new["target"]["counted"] == old["target"]["counted"]
    values = {t: split[t]["value"] for t in TERMS}
    systematic = _quad(values["model"], values["finite_size"], values["protocol"])
    total = _quad(*values.values())
    assert _rel(new["target"]["systematic"], systematic) and _rel(new["target"]["total"], total)
    assert _rel(new["sigma_y_sys_err"], systematic * new["sigma_y"])
    assert _rel(new["sigma_y_total_err"], total * new["sigma_y"])
    assert _rel(new["sigma_y_total_err"], math.hypot(new["sigma_y_err"], new["sigma_y_sys_err"]))
    assert new["sigma_y_sys_err"] < old["sigma_y_sys_err"]  # 3 % instead of the 11 % bound
    # what was before is kept, and which model was used is recorded
    assert new["target"]["split_before"] == old["target"]["split"]
    before = new["target"]["resplit"]["before"]
    assert before["sigma_y_sys_err"] == old["sigma_y_sys_err"]
    assert before["total"] == old["target"]["total"]
    record = new["target"]["resplit"]["error_model"]
    assert record == {k: doc["error_model"][k] for k in ("path", "sha256", "source")}
    assert record["path"] == document_path(model) and "converged" in record["source"]
    # with the reference term as shipped, the other points keep the values of their terms
    # (3 % is below the largest bound)
    for key, p in _points(doc).items():
        if converged != "none" and key != KEY and "resplit" in p["target"]:
            for term in TERMS:
                assert p["target"]["split"][term]["value"] == \
                    _points(published)[key]["target"]["split"][term]["value"], (key, term)


def test_resplit_is_pure_and_can_be_repeated(tmp_path: Path, published: dict[str, Any]) -> None:
    """resplit does not modify its input; a second re-evaluation keeps the first one."""
    original = copy.deepcopy(published)
    first = resplit(published, _model_with(tmp_path, "none"))
    assert published == original
    again = resplit(first, str(SHIPPED))
    point = _points(again)[KEY]
    assert point["target"]["split"] == _points(published)[KEY]["target"]["split"]
    assert point["target"]["split_before"] == _points(first)[KEY]["target"]["split"]
    earlier = point["target"]["resplit"]["before"]
    assert earlier["split_before"] == _points(published)[KEY]["target"]["split"]
    assert earlier["resplit"]["error_model"]["path"] == document_path(tmp_path / "em_new.json")
    # an ErrorModel object: recorded by its path and source, without a file hash
    em = load_error_model(_model_with(tmp_path, "none"))
    assert error_model_record(em)[1]["sha256"] is None
    assert _points(resplit(published, em))[KEY]["target"]["split"] == \
        _points(first)[KEY]["target"]["split"]


def test_resplit_by_the_same_error_model_twice_changes_nothing(
        tmp_path: Path, published: dict[str, Any]) -> None:
    """Exporting twice with the same error model gives the same points: a re-evaluation
    that leaves every term as the last one made with this model adds no level."""
    model = _model_with(tmp_path, "none")
    first = resplit(published, model)
    again = resplit(first, model)
    assert again["points"] == first["points"]
    # a different model still re-evaluates, and keeps the one before
    other = resplit(first, str(SHIPPED))
    assert _points(other)[KEY]["target"]["resplit"]["before"]["resplit"] == \
        _points(first)[KEY]["target"]["resplit"]


# ---------------------------------------------------------------- --systematics count


def _as_count(published: dict[str, Any], key: str, target: float) -> dict[str, Any]:
    """The document with point ``key`` turned into a count-mode point of ``target``
    (command and record; its stored sums are those of report mode, resplit redoes them)."""
    doc = copy.deepcopy(published)
    p = _points(doc)[key]
    p["command"] = p["command"].replace("--systematics report", "--systematics count") \
        .replace("--target-error 0.05", f"--target-error {target:g}")
    p["target"].update(systematics="count", target=target)
    return doc


def test_count_mode_updates_sigma_y_err_and_met(tmp_path: Path,
                                                published: dict[str, Any]) -> None:
    key = "phi0.7_eps0.05_L20"
    doc = _as_count(published, key, 0.14)
    shipped = _points(resplit(doc, str(SHIPPED)))[key]
    old = _points(published)[key]
    total = old["target"]["total"]
    assert _rel(shipped["target"]["counted"], total) and shipped["target"]["met"]  # 11 %
    assert _rel(shipped["sigma_y_err"], total * old["sigma_y"])
    assert _rel(shipped["sigma_y_err"], shipped["sigma_y_total_err"])
    assert shipped["target"]["resplit"]["before"]["sigma_y_err"] == old["sigma_y_err"]
    assert "changed from" in shipped["target"]["resplit"]["sigma_y_err"]

    def larger_bias(data: dict[str, Any]) -> None:
        soft = next(m for m in data["models"] if m["name"] == "soft")
        entry = next(b for b in soft["bias"] if b["phi"] == 0.7)
        entry.update(value=-0.12, noise=0.03)

    new_doc = resplit(doc, _model_with(tmp_path, edit=larger_bias))
    point = _points(new_doc)[key]
    assert point["target"]["split"]["model"]["value"] > 0.12
    assert point["target"]["counted"] > 0.14 and not point["target"]["met"]
    assert point["target"]["flags"][-1].startswith("target_not_met: 14.")
    assert _rel(point["sigma_y_err"], point["target"]["counted"] * point["sigma_y"])
    assert new_doc["error_model"]["sigma_y_err_changed"] == [key]


def test_count_mode_target_below_the_new_systematics_is_refused(
        tmp_path: Path, published: dict[str, Any]) -> None:
    doc = _as_count(published, KEY, 0.05)  # the shipped 11 % model term alone reach 5 %
    with pytest.raises(ValueError, match=rf"point {KEY}: cannot re-plan with the error model "
                       rf"'{SHIPPED}': target_error = 0.05 is unreachable"):
        resplit(doc, str(SHIPPED))


# ------------------------------------------------------------- points left as they are


@pytest.mark.parametrize(("edit", "reason"), [
    (lambda p: p.pop("target"), "not a target measurement"),
    (lambda p: p.update(command=None, command_note="the record predates fixed_values"),
     r"no planner inputs or command to rebuild its plan from \(the record predates "
     r"fixed_values\)"),
    (lambda p: p.update(sigma_y=None), "no sigma_y"),
])
def test_points_that_cannot_be_re_evaluated_are_left_alone(edit: Any, reason: str,
                                                           published: dict[str, Any]) -> None:
    doc = copy.deepcopy(published)
    edit(_points(doc)[KEY])
    before = copy.deepcopy(_points(doc)[KEY])
    out = resplit(doc, str(SHIPPED))
    assert _points(out)[KEY] == before
    assert re.search(reason, out["error_model"]["not_re_evaluated"][KEY])
    assert KEY not in out["error_model"]["re_evaluated"]


@pytest.mark.parametrize(("command", "message"), [
    ("lmp -in run.lmp", "is not a 'wetgran measure' line"),
    ("wetgran measure --phi 0.78 --eps 0.05 --bogus 1", r"cannot be parsed \(.*--bogus"),
    ("wetgran measure --phi 0.78 --eps 0.05 --seeds 4", "has no --target-error"),
    ("wetgran measure --phi 0.8 --eps 0.05 --target-error 0.05 --systematics report",
     "plans phi 0.8, eps 0.05, L 20, not the point's"),
])
def test_replan_refuses_commands_it_cannot_use(command: str, message: str,
                                               published: dict[str, Any],
                                               capsys: pytest.CaptureFixture[str]) -> None:
    entry = dict(_points(published)[KEY], command=command)
    with pytest.raises(ValueError, match=rf"point {KEY}: .*{message}"):
        replan(entry, load_error_model(SHIPPED))
    assert capsys.readouterr().err == ""  # the parser's message is in the exception only


def test_replan_refuses_an_error_model_of_another_scene(published: dict[str, Any]) -> None:
    """A point of frictional disks (its key) is not re-planned with the disks' model."""
    key = f"{KEY}_mu0.5"
    entry = dict(_points(published)[KEY], key=key)
    with pytest.raises(ValueError, match=rf"point {key}: cannot re-plan with the error model "
                                         r"'.*': scene mu0\.5 \(.*\) is not the scene of the "
                                         r"error model"):
        replan(entry, load_error_model(SHIPPED))


def test_settings_left_to_the_planner_must_come_out_as_measured(
        tmp_path: Path, published: dict[str, Any]) -> None:
    """A command without --integrator/--dt/--C: the planner chooses the contact model (with
    the frozen model the point was planned with the most accurate, gear, since none is
    within half the target); a model in which another one is within its share would
    choose that: refused.  Both models are given explicitly (not the package's of today)."""
    entry = dict(_points(published)[KEY])
    entry["command"] = entry["command"].replace("--integrator verlet --dt 0.002 --C 100 ", "")
    assert replan(entry, load_error_model(SHIPPED)).contact.name == "gear"

    def tiny_soft_bias(data: dict[str, Any]) -> None:
        soft = next(m for m in data["models"] if m["name"] == "soft")
        soft["bias"][-1].update(value=0.0, noise=0.001)

    em = load_error_model(_model_with(tmp_path, "none", edit=tiny_soft_bias))
    with pytest.raises(ValueError, match=rf"point {KEY}: with the error model '.*em_new.json' "
                       r"the planner chooses other settings .* than those measured"):
        replan(entry, em)


# -------------------------------------------------------------- JSON as a source

FIT_RTOL = 1e-5
"""Relative tolerance on the fits of a document exported again.  The points are carried
unchanged and compared exactly; the fits are fitted again, by nonlinear least squares
whose stopping point depends on the round-off of the BLAS kernels, which OpenBLAS picks
at run time by the CPU: the fixture refit identically in the fresh clone of 2026-12-21,
and with the same package versions differs from a refit on an AMD EPYC by up to 4.3e-7
(the four-parameter fit of free exponents and phi_rcp, whose phi_rcp and phi exponent
are correlated at 0.90).  A refit on the same machine is identical to the last bit."""


def _assert_close_tree(a: Any, b: Any, rtol: float, path: str = "fits") -> None:
    """``a == b`` with numbers equal to ``rtol`` (relative) and everything else exactly."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))} differ"
        for k in a:
            _assert_close_tree(a[k], b[k], rtol, f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), f"{path}: length {len(a)} against {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_close_tree(x, y, rtol, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=rtol, nan_ok=True), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def _with_banding(point: dict[str, Any]) -> dict[str, Any]:
    """``point`` with the null banding entries an export adds where they are missing."""
    new = dict(point)
    if not isinstance(new.get("banding"), dict):
        new["banding"] = unmeasured_banding(point["seeds"], point["curves"]["rate"])
    for name in ("sigma_y_above_onset", "sigma_y_above_onset_err", "above_onset"):
        new.setdefault(name, None)
    return new


@pytest.mark.parametrize("name", ["copy.json", "copy.data"])
def test_json_source_round_trips(name: str, tmp_path: Path, published: dict[str, Any],
                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Exported again without --error-model, a document gives the same points (found by
    its suffix or by its format field), versions and fits."""
    source = tmp_path / name
    shutil.copyfile(DOC, source)
    out = tmp_path / "again.json"
    assert cli.main(["export", str(source), "--out", str(out)]) == 0
    n_sy = sum(p["sigma_y"] is not None for p in published["points"])
    assert capsys.readouterr().out.strip() == \
        f"{len(published['points'])} point(s), {n_sy} with a yield stress: {out}"
    doc = json.loads(out.read_text())
    # carried as they are, but a point exported before it gets the null banding object
    assert doc["format"] == FORMAT and doc["points"] == [_with_banding(p)
                                                         for p in published["points"]]
    assert all(p["banding"]["onset_rate"] is None and p["banding"]["seeds"] == p["seeds"]
               and p["sigma_y_above_onset"] is None for p in doc["points"])
    assert doc["versions"] == published["versions"]
    _assert_close_tree(doc["fits"], published["fits"], FIT_RTOL)
    assert doc["replaced"] == [] and "error_model" not in doc
    assert doc["sources"] == [{"path": document_path(source), "format": FORMAT, "n_points": 29,
                               "created_utc": published["created_utc"], "n_replaced": 0}]


def _results_file(path: Path, entry: dict[str, Any], sigma_y: float) -> Path:
    """A results file holding the point of ``entry`` (two seeds' stored parameters, its
    measurement with ``sigma_y``), written directly: nothing is run."""
    rf = ResultsFile(path)
    ids = []
    versions = {"lammps": "test", "plugin": "test", "wetgran": "test"}
    for seed in (1, 2):
        params = RunParams(model=ModelParams(eps=entry["eps"], C=100.0),
                           system=SystemParams(phi=entry["phi"], length=entry["length"],
                                               seed=seed), ladder=preset("quick"))
        rf.add_run(params.run_id, params.to_dict(), {"wall_time": 1.5}, versions)
        ids.append(params.run_id)
    tree = _tree_of(entry)
    tree.update(run_ids=json.dumps(ids), flags=json.dumps([]), n_seeds=2, seeds=[1, 2],
                sigma_y=sigma_y)
    for fit in tree["fits"].values():
        fit["params"] = json.dumps(fit["params"])
        fit["flags"] = json.dumps(fit["flags"])
    rf.add_group(f"measurements/{entry['key']}", tree)
    return path


@pytest.mark.parametrize("h5_first", [True, False])
def test_results_file_point_replaces_the_json_one(h5_first: bool, tmp_path: Path,
                                                  published: dict[str, Any],
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    h5 = _results_file(tmp_path / "remeasured.h5", _points(published)[KEY], 0.5)
    files = [str(h5), str(DOC)] if h5_first else [str(DOC), str(h5)]
    out = tmp_path / "merged.json"
    assert cli.main(["export", *files, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines() == [
        f"wetgran export: note: {KEY} of '{document_path(DOC)}' replaced by the one in "
        f"'{document_path(h5)}'"]
    doc = json.loads(out.read_text())
    assert doc["replaced"] == [{"key": KEY, "source": document_path(DOC), "by": document_path(h5)}]
    points = _points(doc)
    assert len(points) == 29 and points[KEY]["source"] == document_path(h5)
    assert points[KEY]["sigma_y"] == 0.5 and "target" not in points[KEY]
    assert points[KEY]["command"].startswith("wetgran measure --phi 0.78 --eps 0.05")
    for key, p in points.items():  # the others as they were, with remapped versions
        runs = p["runs"]
        if key != KEY:
            assert {k: v for k, v in p.items() if k != "runs"} == \
                {k: v for k, v in _with_banding(_points(published)[key]).items() if k != "runs"}
        for run in runs:
            wetgran_version = doc["versions"][run["versions"]]["versions"]["wetgran"]
            assert wetgran_version == ("test" if key == KEY else "0.1.0")
    n_old = sum(len(p["runs"]) for k, p in _points(published).items() if k != KEY)
    assert sorted(v["n_runs"] for v in doc["versions"]) == [2, n_old]
    by_path = {s["path"]: s for s in doc["sources"]}
    doc_entry, h5_entry = by_path[document_path(DOC)], by_path[document_path(h5)]
    assert doc_entry["n_points"] == 29 and doc_entry["n_replaced"] == 1
    assert h5_entry == {"path": document_path(h5), "n_runs": 2, "n_measurements": 1}
    assert KEY in doc["fits"]["eq7"]["points"]


def test_the_same_point_twice_stays_an_error(tmp_path: Path, published: dict[str, Any]) -> None:
    h5 = _results_file(tmp_path / "a.h5", _points(published)[KEY], 0.5)
    shutil.copyfile(h5, tmp_path / "b.h5")
    with pytest.raises(ValueError, match=rf"state point {KEY} is in both '.*a.h5' and"):
        build_document([h5, tmp_path / "b.h5", DOC])
    shutil.copyfile(DOC, tmp_path / "again.json")
    with pytest.raises(ValueError, match=r"state point phi0.45_eps0.05_L20 is in both"):
        build_document([DOC, tmp_path / "again.json"])


# ---------------------------------------------------------------------- bad input


@pytest.mark.parametrize(("setup", "message"), [
    ("missing", "cannot read the error model '{d}/em.json': No such file or directory"),
    ("broken", "error model '{d}/em.json' is not valid JSON"),
    ("foreign", "error model {d}/em.json is not a 'wetgran-error-model' file"),
])
def test_bad_error_model_one_line(setup: str, message: str, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    d = str(tmp_path)
    if setup == "broken":
        (tmp_path / "em.json").write_text("{")
    elif setup == "foreign":
        (tmp_path / "em.json").write_text('{"format": "something else"}')
    out = tmp_path / "x.json"
    assert cli.main(["export", str(DOC), "--error-model", f"{d}/em.json",
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("wetgran export: error: ")
    assert message.format(d=d) in lines[0]
    assert not out.exists()

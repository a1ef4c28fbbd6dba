"""Tests of wetgran.phase_data and 'wetgran export': HDF5 -> JSON -> report.

A tiny but real sweep (3 phi x 2 eps, 2 seeds, L = 6, about 6 s) is run once per
module; the export, the report from its JSON and the reproduction commands are
checked against the results file it wrote.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import h5py
import matplotlib.image
import numpy as np
import pytest

import wetgran.report as report_module
import wetgran.report.figures as report_figures
import wetgran.report.markdown as report_markdown
from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL
from wetgran import cli, options
from wetgran.analyse.banding import NO_PROFILES_RULE
from wetgran.analyse.banding_calibration import detector_record
from wetgran.measure import StatePoint, sweep
from wetgran.params import IntegrationParams, ModelParams, RunParams, SystemParams, preset
from wetgran.phase_data import (
    BANDING_FIELDS,
    FORMAT,
    _tree_of,
    banding_of,
    build_document,
    export_phase_diagram,
    load_phase_json,
    measure_command,
    scaling_fits,
    unmeasured_banding,
    write_json_atomic,
)
from wetgran.phase_data.common import document_path
from wetgran.report import load_measurements, make_report
from wetgran.storage import ResultsFile

PHIS = (0.72, 0.76, 0.8)
EPSS = (0.01, 0.05)
SEEDS = (1, 2)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real sweep without dumps (no velocity profile, hence no shear-banding flag)."""
    out = tmp_path_factory.mktemp("phase") / "sweep.h5"
    sweep([StatePoint(p, e, 6.0) for p in PHIS for e in EPSS], out, seeds=SEEDS,
          ladder=TINY_LADDER, model=TINY_MODEL, integration=TINY_INTEGRATION, dump_frames=0,
          n_boot=50)
    return out


@pytest.fixture(scope="module")
def exported(sweep_file: Path) -> tuple[Path, dict[str, Any]]:
    out = sweep_file.with_name("phase_diagram.json")
    doc = export_phase_diagram([sweep_file], out)
    return out, doc


def _runs_of_command(command: str) -> list[str]:
    """Run ids that a 'wetgran measure' line would compute (parsed by the real CLI)."""
    argv = shlex.split(command)
    assert argv[:2] == ["wetgran", "measure"]
    opts = options.merged(options.build_parser().parse_args(argv[1:]))
    ladder = options.ladder_params(opts)
    model, integration = options.model_params(opts), options.integration_params(opts)
    first, n = int(opts.get("first_seed", 1)), int(opts.get("seeds", 1))
    return [RunParams(model=replace(model, eps=float(opts["eps"])), integration=integration,
                      ladder=ladder,
                      system=SystemParams(phi=float(opts["phi"]), length=float(opts["length"]),
                                          seed=s)).run_id
            for s in range(first, first + n)]


# --------------------------------------------------------------------------- export


def test_export_has_every_point_with_its_numbers(sweep_file: Path,
                                                 exported: tuple[Path, dict[str, Any]]) -> None:
    path, doc = exported
    on_disk = json.loads(path.read_text())
    assert on_disk["format"] == FORMAT and on_disk["points"] == doc["points"]
    ms = {m.key: m for m in load_measurements(sweep_file)}
    assert sorted(p["key"] for p in doc["points"]) == sorted(ms)
    assert [(p["phi"], p["eps"]) for p in doc["points"]] == [(p, e) for p in PHIS for e in EPSS]
    rf = ResultsFile(sweep_file)
    for p in doc["points"]:
        m = ms[p["key"]]
        assert p["seeds"] == list(SEEDS) and p["length"] == 6.0
        assert p["run_ids"] == list(m.run_ids)
        assert p["failed_runs"] == [] and {r["status"] for r in p["runs"]} == {"finished"}
        assert p["sigma_y"] == pytest.approx(m.sigma_y) and p["sigma_y"] > 0
        assert p["sigma_y_err"] == pytest.approx(m.sigma_y_err)
        assert p["principal"]["sigma1"] == pytest.approx(m.stress.sigma1)
        for comp, fit in m.fits.items():
            assert p["offsets"][comp]["value"] == pytest.approx(fit.offset)
            assert p["offsets"][comp]["error"] == pytest.approx(fit.offset_err)
        assert p["flags"] == list(m.flags)
        walls = [rf.read_run(r)["data"]["wall_time"] for r in m.run_ids]
        assert p["cpu_seconds"] == pytest.approx(sum(walls)) and p["cpu_seconds"] > 0
        assert np.allclose(p["curves"]["Sxy"], m.values["Sxy"])
        with h5py.File(sweep_file, "r") as f:
            stored = f[f"measurements/{p['key']}/energy_balance"]
            np.testing.assert_array_equal(p["energy_balance"]["ratio"], stored["ratio"][()])
            assert p["energy_balance"]["n_seeds"] == stored.attrs["n_seeds"] == len(SEEDS)
    assert doc["versions"] and doc["versions"][0]["n_runs"] == len(PHIS) * len(EPSS) * len(SEEDS)
    assert doc["sources"] == [{"path": document_path(sweep_file), "n_runs": 12,
                               "n_measurements": 6}]
    # no time series: a few kB per point
    assert path.stat().st_size < 12_000 * len(doc["points"])


def test_every_point_carries_banding_and_the_detector_record(
        exported: tuple[Path, dict[str, Any]]) -> None:
    path, doc = exported
    assert doc["banding_detector"] == detector_record()
    assert doc["banding_detector"]["false_positive_rate"]["n"] == 372
    # with the null rate of every calibrated box, the base one up to L = 20
    sizes = doc["banding_detector"]["false_positive_by_length"]
    assert [e["length"] for e in sizes] == [6.0, 10.0, 20.0, 40.0, 80.0]
    assert [e["null_rate"] for e in sizes][:3] == [0.05] * 3
    for p in doc["points"]:
        b = p["banding"]
        assert set(BANDING_FIELDS) <= set(b) and b["seeds"] == p["seeds"]
        assert b["onset_rate"] is None and b["seeds_banded"] == [0] * len(p["curves"]["rate"])
        assert b["rule"] == NO_PROFILES_RULE and b["width"] == [None] * len(b["rates"])
        assert p["sigma_y_above_onset"] is None and p["sigma_y_above_onset_err"] is None
    back = load_phase_json(path)
    assert all(m.banding is not None and m.banding.seeds == SEEDS for m in back.measurements)


def test_banding_of_an_entry() -> None:
    assert banding_of({}) == (None, None)
    assert banding_of({"banding": unmeasured_banding([1, 2])}) == (None, None)


def test_commands_reproduce_the_stored_runs(exported: tuple[Path, dict[str, Any]]) -> None:
    _, doc = exported
    for p in doc["points"]:
        assert p["command"] is not None, p.get("command_note")
        assert _runs_of_command(p["command"]) == p["run_ids"]
        assert "--rates 0.1,0.05,0.02" in p["command"]  # the tiny ladder is no preset


def test_fits_in_the_export(exported: tuple[Path, dict[str, Any]]) -> None:
    _, doc = exported
    fits = doc["fits"]
    assert fits["eq7"]["points"] == [p["key"] for p in doc["points"]]
    assert set(fits["eq6"]) == {"0.01", "0.05"}
    free = fits["free_exponents"]
    assert set(free["params"]) == {"prefactor", "eps_exponent", "phi_exponent"}
    assert free["dof"] == 3
    assert free["errors_scaled"]["eps_exponent"] == pytest.approx(
        free["errors"]["eps_exponent"] * max(1.0, math.sqrt(free["chi2"] / free["dof"])))
    rcp = fits["free_exponents_phi_rcp"]
    if rcp is None:  # 6 points may not constrain 4 parameters: then the reason is given
        assert "free_exponents_phi_rcp" in fits["not_fitted"]
    else:
        assert rcp["params"]["phi_rcp"] > max(PHIS)


def test_export_of_several_files_and_duplicates(sweep_file: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy.h5"
    shutil.copyfile(sweep_file, copy)
    with pytest.raises(ValueError, match=r"state point phi0.72_eps0.01_L6 is in both"):
        build_document([sweep_file, copy])
    with pytest.raises(ValueError, match="no results file given"):
        build_document([])


def edited_copy(sweep_file: Path, path: Path, key: str,
                edit: Callable[[dict[str, Any]], None]) -> Path:
    """A copy of the sweep with measurement ``key`` changed by ``edit``."""
    shutil.copyfile(sweep_file, path)
    rf = ResultsFile(path)
    tree = rf.read_group(f"measurements/{key}")
    assert math.isfinite(tree["sigma_y"])
    edit(tree)
    rf.add_group(f"measurements/{key}", tree, overwrite=True)
    return path


def test_banded_point_has_flag_and_no_number(sweep_file: Path, tmp_path: Path) -> None:
    key = "phi0.8_eps0.05_L6"

    def band(tree: dict[str, Any]) -> None:
        tree["flags"] = json.dumps([*json.loads(tree["flags"]), "shear_banding"])

    doc = build_document([edited_copy(sweep_file, tmp_path / "banded.h5", key, band)])
    point = next(p for p in doc["points"] if p["key"] == key)
    assert point["sigma_y"] is None and point["sigma_y_err"] is None
    assert point["principal"]["sigma1"] is None
    assert "shear_banding" in point["flags"] and "shear banding" in point["withheld"]
    assert point["offsets"]["Sxy"]["value"] is not None  # measured stresses stay
    assert key not in doc["fits"]["eq7"]["points"]
    assert len(doc["fits"]["eq7"]["points"]) == 5


def test_no_plateau_exports_null(sweep_file: Path, tmp_path: Path) -> None:
    key = "phi0.72_eps0.01_L6"

    def no_plateau(tree: dict[str, Any]) -> None:
        for name in ("sigma_y", "sigma_y_err", "sigma1", "sigma1_err", "sigma2", "sigma2_err"):
            tree[name] = math.nan
        tree["fits"]["Sxy"]["offset"] = math.nan
        tree["flags"] = json.dumps(["Sxy:no_plateau"])

    out = tmp_path / "np.json"
    export_phase_diagram([edited_copy(sweep_file, tmp_path / "np.h5", key, no_plateau)], out)
    text = out.read_text()
    assert "NaN" not in text  # strict JSON
    point = next(p for p in json.loads(text)["points"] if p["key"] == key)
    assert point["sigma_y"] is None and point["offsets"]["Sxy"]["value"] is None
    assert point["flags"] == ["Sxy:no_plateau"]


def test_energy_balance_is_carried_when_stored(sweep_file: Path, tmp_path: Path) -> None:
    """A measurement's energy_balance group (per rate, per seed) goes to the JSON and back."""
    key = "phi0.76_eps0.05_L6"
    n = len(TINY_LADDER.rates)
    per_seed = np.array([[1.0, 0.98, 1.02], [0.97, 1.01, np.nan]])
    group = {"rate": np.array(TINY_LADDER.rates), "ratio": np.nanmean(per_seed, axis=0),
             "error": np.full(n, 0.01), "n_seeds": 2, "per_seed": per_seed,
             "per_seed_err": np.full((2, n), 0.01), "missing": ""}

    def add_balance(tree: dict[str, Any]) -> None:
        tree["energy_balance"] = group

    doc = build_document([edited_copy(sweep_file, tmp_path / "eb.h5", key, add_balance)])
    point = next(p for p in doc["points"] if p["key"] == key)
    assert point["energy_balance"]["per_seed"] == [[1.0, 0.98, 1.02], [0.97, 1.01, None]]
    assert point["energy_balance"]["n_seeds"] == 2
    assert all(p["energy_balance"]["per_seed"] for p in doc["points"])  # the sweep's own
    tree = _tree_of(point)
    np.testing.assert_array_equal(tree["energy_balance"]["per_seed"], per_seed)
    np.testing.assert_array_equal(tree["energy_balance"]["rate"], TINY_LADDER.rates)


def test_atomic_write_keeps_the_old_file(tmp_path: Path) -> None:
    out = tmp_path / "doc.json"
    write_json_atomic({"a": 1}, out)
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        write_json_atomic({"a": math.nan}, out)
    assert json.loads(out.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["doc.json"]  # no temporaries left


# ------------------------------------------------------------------ the commands


def _params(seed: int, **model: Any) -> dict[str, Any]:
    return RunParams(model=ModelParams(eps=0.05, **model),
                     system=SystemParams(phi=0.8, length=20.0, seed=seed),
                     ladder=preset("quick")).to_dict()


def test_command_of_a_preset_ladder() -> None:
    command, note = measure_command([_params(3), _params(4), _params(5)])
    assert note is None
    assert "--preset quick" in command and "--seeds 3 --first-seed 3" in command
    assert "--C 300 " in command and "--dt 0.001 " in command  # defaults written out
    assert _runs_of_command(command) == [RunParams.from_dict(_params(s)).run_id
                                         for s in (3, 4, 5)]


def test_command_of_a_gear_run() -> None:
    params = RunParams(model=ModelParams(eps=0.01), system=SystemParams(phi=0.8, seed=1),
                       integration=IntegrationParams(integrator="gear"),
                       ladder=preset("standard")).to_dict()
    command, note = measure_command([params])
    assert note is None and "--integrator gear" in command and "--preset standard" in command
    assert _runs_of_command(command) == [RunParams.from_dict(params).run_id]
    verlet, _ = measure_command([_params(1)])
    assert "--integrator" not in verlet  # the default is not written (run ids unchanged)


@pytest.mark.parametrize(
    ("params", "note"),
    [([_params(1), _params(3)], r"seeds \[1, 3\] are not consecutive"),
     ([_params(1, Fc=2.0)], r"model.Fc = 2.0 differs from its default and has no option"),
     ([_params(1), _params(2, C=100.0)], "differ in more than the seed"),
     ([], "no stored runs")],
)
def test_command_not_expressible(params: list[dict[str, Any]], note: str) -> None:
    command, why = measure_command(params)
    assert command is None
    assert why is not None and re.search(note, why)


# ---------------------------------------------------------------------- report


def stub_plot(m: Any, path: Path) -> Path:
    """Stand-in for the per-measurement figures (tested in test_report.py): keeps tests fast."""
    path.write_bytes(PNG_SIGNATURE)
    return path


@pytest.fixture
def fast_report(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(report_module, "plot_fig2", stub_plot)
    monkeypatch.setattr(report_module, "plot_ladder", stub_plot)


@pytest.mark.usefixtures("fast_report")
def test_report_from_json_matches_report_from_hdf5(
        sweep_file: Path, exported: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    path, _ = exported
    from_h5 = make_report(sweep_file, tmp_path / "h5")
    from_json = make_report(path, tmp_path / "json")
    names = [f.name for f in from_json.figures]
    assert names == [f.name for f in from_h5.figures]
    assert {"fig3_sigma_phi.png", "fig4_sigma_eps.png", "fig5_collapse.png",
            "fig_phase_diagram.png"} <= set(names)
    for figure in from_json.figures:
        assert figure.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(tmp_path / "json" / "fig_phase_diagram.png")
    assert float(np.ptp(image[..., :3])) > 0
    text = from_json.markdown.read_text(encoding="utf-8")
    assert "## Eq. 7 with free exponents" in text and "| a, b free |" in text
    # the measurement tables agree line by line (the source line differs)
    h5_rows = [r for r in from_h5.markdown.read_text(encoding="utf-8").splitlines()
               if r.startswith("| phi")]
    assert h5_rows and h5_rows == [r for r in text.splitlines() if r.startswith("| phi")]


def test_round_trip_measurements(sweep_file: Path,
                                 exported: tuple[Path, dict[str, Any]]) -> None:
    path, doc = exported
    back = load_phase_json(path)
    original = load_measurements(sweep_file)
    assert [m.key for m in back.measurements] == [m.key for m in original]
    for a, b in zip(back.measurements, original, strict=True):
        assert (a.phi, a.eps, a.length, a.n_seeds, a.run_ids, a.flags) == \
            (b.phi, b.eps, b.length, b.n_seeds, b.run_ids, b.flags)
        assert a.stress == b.stress
        np.testing.assert_array_equal(a.rate, b.rate)
        for name in b.values:
            np.testing.assert_array_equal(a.values[name], b.values[name])
            np.testing.assert_array_equal(a.errors[name], b.errors[name])
        assert a.fits.keys() == b.fits.keys()
        for comp in b.fits:
            assert a.fits[comp] == b.fits[comp]
        assert b.energy_balance  # stored by the sweep, one per rate
        assert len(a.energy_balance) == len(b.energy_balance)
        for ea, eb in zip(a.energy_balance, b.energy_balance, strict=True):
            for name in ("rate", "ratio", "error", "per_seed", "per_seed_err"):
                np.testing.assert_array_equal(getattr(ea, name), getattr(eb, name))
            assert ea.missing == eb.missing and ea.flagged == eb.flagged
    assert back.phase_diagram is not None
    assert back.phase_diagram.B == doc["fits"]["eq7"]["params"]["prefactor"]
    assert {r.run_id for r in back.runs} == ResultsFile(sweep_file).finished_runs()


def test_phase_map_marks_flagged_points(exported: tuple[Path, dict[str, Any]],
                                        tmp_path: Path) -> None:
    """Points without a number are left out of the contours and the fits, but drawn."""
    path, _ = exported
    edited = json.loads(path.read_text())
    edited["points"][0].update(sigma_y=None, flags=["Sxx:no_plateau"])
    edited["points"][1].update(sigma_y=None, flags=["shear_banding"])
    edited["points"][2]["flags"] = ["not_stationary@0.02"]
    edited["points"][3]["flags"] = []  # the tiny ladder's 3 rates flag few_points
    for fit in edited["points"][3]["fits"].values():
        fit["flags"] = []
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(edited))
    ms = load_phase_json(out).measurements
    assert [report_figures._point_class(m) for m in ms[:4]] == [
        "no number", "banded", "flagged", "clean"]
    figure = report_module.plot_phase_map(ms, tmp_path / "map.png")
    image = matplotlib.image.imread(figure)
    assert image.shape[0] > 100 and float(np.ptp(image[..., :3])) > 0
    section = report_markdown.free_exponent_section(ms)
    assert "| a, b free |" in section and "4 points" in section


# ------------------------------------------------------------------------- CLI


@pytest.mark.usefixtures("fast_report")
def test_cli_export_and_report(sweep_file: Path, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "data" / "pd.json"
    out.parent.mkdir()
    assert cli.main(["export", str(sweep_file), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"6 point(s), 6 with a yield stress: {out}"
    assert json.loads(out.read_text())["format"] == FORMAT
    assert cli.main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "fig_phase_diagram.png").exists()


def test_cli_export_subprocess(sweep_file: Path, tmp_path: Path) -> None:
    """The installed entry point, once: exit status and output of a real process."""
    out = tmp_path / "pd.json"
    res = subprocess.run([sys.executable, "-m", "wetgran.cli", "export", str(sweep_file),
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(out.read_text())["points"]


@pytest.mark.parametrize(
    ("setup", "command", "message"),
    [("none", "export", "results file '{d}/missing.h5' does not exist"),
     ("runs_only", "export", "no measurements in {d}/runs.h5: a sweep writes them when"),
     ("none", "export_bad_dir", "directory '{d}/nodir' does not exist"),
     ("foreign_json", "report", "is not a wetgran phase-diagram file"),
     ("broken_json", "report", "is not JSON"),
     ("none", "report_missing_json", "phase-diagram file '{d}/missing.json' does not exist")],
)
def test_cli_bad_input(setup: str, command: str, message: str, tmp_path: Path,
                       sweep_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = str(tmp_path)
    if setup == "runs_only":
        rf = ResultsFile(tmp_path / "runs.h5")
        with h5py.File(sweep_file, "r") as f:
            rid = next(iter(f["runs"]))
        run = ResultsFile(sweep_file).read_run(rid)
        rf.add_run(rid, run["params"], {"wall_time": 1.0}, run["versions"])
    (tmp_path / "foreign.json").write_text('{"points": []}')
    (tmp_path / "broken.json").write_text("{")
    args = {"export": ["export", f"{d}/missing.h5" if setup == "none" else f"{d}/runs.h5"],
            "export_bad_dir": ["export", str(sweep_file), "--out", f"{d}/nodir/x.json"],
            "report": ["report", f"{d}/{'foreign' if setup == 'foreign_json' else 'broken'}.json"],
            "report_missing_json": ["report", f"{d}/missing.json"]}[command]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert message.format(d=d) in lines[0]


def test_scaling_fits_skip_points_without_numbers() -> None:
    points = [{"key": "a", "phi": 0.7, "eps": 0.01, "sigma_y": None, "sigma_y_err": None},
              {"key": "b", "phi": 0.8, "eps": 0.01, "sigma_y": 0.4, "sigma_y_err": 0.01}]
    fits = scaling_fits(points)
    assert fits["eq7"] is None and fits["free_exponents"] is None
    assert "got 1" in fits["not_fitted"]["eq7"]


@pytest.mark.parametrize(("given", "recorded"), [
    ("runs/a.h5", "runs/a.h5"),
    ("../elsewhere/a.h5", "../elsewhere/a.h5"),
    ("{cwd}/runs/a.h5", "runs/a.h5"),
    ("/scratch/someone/runs/a.h5", "a.h5"),
])
def test_a_document_names_its_files_without_the_machines_directories(
        given: str, recorded: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert document_path(given.format(cwd=tmp_path)) == recorded


def test_an_export_from_absolute_paths_records_no_directory(
        sweep_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "elsewhere"
    work.mkdir()
    monkeypatch.chdir(work)
    doc = export_phase_diagram([sweep_file.resolve()], work / "pd.json")
    text = json.dumps(doc)
    assert str(sweep_file.parent) not in text
    assert doc["sources"][0]["path"] == sweep_file.name
    assert all(p["source"] == sweep_file.name for p in doc["points"])

"""Tests of wetgran.report: figures and markdown report of a results file."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import h5py
import matplotlib.image
import numpy as np
import pytest

import wetgran.report as report_module
from wetgran.params import ModelParams, RunParams, SystemParams, preset
from wetgran.reduce.offsets import MODELS
from wetgran.reduce.scaling import fit_eq7
from wetgran.reduce.stress import principal_stresses, von_mises_from_components
from wetgran.report import ReportResult, format_pm, make_report
from wetgran.storage import ResultsFile, ResultsFileError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RATES = np.geomspace(0.2, 0.001, 8)  # ladder order: fast -> slow
B_TRUE = 9.5
VERSIONS = {"lammps": "2025.7.22.4.0", "plugin": "0.1.0", "wetgran": "0.1.0",
            "python": "3.11.2", "numpy": "2.4.6", "h5py": "3.16.0", "hdf5": "1.14.6"}
# (phi, eps, sigma_y error): sigma_y = B_TRUE eps^(1/2) (phi/(0.84 - phi))^(2/3) phi^2
CASES = [(0.7, 0.01, 0.02), (0.8, 0.01, 0.03), (0.8, 0.05, 0.05)]
DIRECTION = np.array([0.9, 0.7, -0.3])  # (Sxx, Syy, Sxy) of the offsets, up to a scale


def eq7(phi: float, eps: float, b: float) -> float:
    """Eq. 7 written out independently of wetgran."""
    return b * math.sqrt(eps) * (phi / (0.84 - phi)) ** (2.0 / 3.0) * phi**2


def key_of(phi: float, eps: float) -> str:
    return f"phi{phi:g}_eps{eps:g}_L20"


def add_runs(rf: ResultsFile, phi: float, eps: float, seeds: tuple[int, ...],
             versions: dict[str, str]) -> list[str]:
    ids = []
    for seed in seeds:
        params = RunParams(model=ModelParams(eps=eps), system=SystemParams(phi=phi, seed=seed),
                           ladder=preset("quick"))
        n = len(params.ladder.rates)
        zeros = np.zeros(n)
        summary = {name: zeros for name in ("Sxx", "Sxx_err", "Syy", "Syy_err", "Sxy",
                                            "Sxy_err", "T_G", "T_G_err", "z_bridge",
                                            "z_bridge_err", "rupture_rate")}
        series = {"00": {"strain": np.linspace(0, 1, 5), "Sxx": np.ones(5), "Syy": np.ones(5),
                         "Sxy": np.ones(5), "T_G": np.ones(5), "bridges": np.ones(5),
                         "rate": 0.1, "start_index": 1}}
        data = {"summary": {"rate": np.array(params.ladder.rates), **summary}, "series": series}
        rf.add_run(params.run_id, params.to_dict(), data, versions)
        ids.append(params.run_id)
    return ids


ENERGY_CASE = (0.8, 0.01)
"""The measurement that has an energy balance stored; the others have none (older files)."""


def energy_group() -> dict[str, Any]:
    """Per-seed energy ratios of two seeds; the slowest rate is off by 10 %."""
    per_seed = np.vstack([np.full(RATES.size, 0.99), np.full(RATES.size, 1.01)])
    per_seed[:, -1] = [0.90, 0.91]
    return {"rate": RATES, "ratio": per_seed.mean(axis=0), "error": np.full(RATES.size, 0.01),
            "n_seeds": 2, "per_seed": per_seed, "per_seed_err": np.full((2, RATES.size), 0.004),
            "missing": ""}


def measurement(phi: float, eps: float, sigma_err: float, run_ids: list[str],
                syy_model: str = "power") -> dict[str, Any]:
    """A measurement group whose curves follow the fitting models exactly (plus noise)."""
    sigma_y = eq7(phi, eps, B_TRUE)
    s0 = DIRECTION * sigma_y / von_mises_from_components(*DIRECTION)
    params = {"Sxx": ("exponential", {"S0": s0[0], "A": 2.0 * sigma_y, "gamma0": 0.03}),
              "Syy": (syy_model, {"S0": s0[1], "A": sigma_y, "b": 0.7}),
              "Sxy": ("linear", {"S0": s0[2], "A": -3.0 * sigma_y})}
    rng = np.random.default_rng(int(1000 * phi + 100 * eps))
    group: dict[str, Any] = {"rate": RATES}
    fits: dict[str, Any] = {}
    for i, comp in enumerate(("Sxx", "Syy", "Sxy")):
        model, p = params[comp]
        name = "power_law" if model == "power" else model
        clean = MODELS[name].evaluate(RATES, *p.values()) if name in MODELS else s0[i] + RATES
        err = np.full(RATES.size, 0.01 * sigma_y)
        group[comp] = clean + err * rng.standard_normal(RATES.size)
        group[f"{comp}_err"] = err
        fits[comp] = {"model": model, "offset": float(s0[i]), "offset_err": 0.004 * sigma_y,
                      "params": json.dumps(p), "flags": json.dumps([])}
    fits["Syy"]["flags"] = json.dumps(["no_plateau"]) if phi == 0.7 else json.dumps([])
    group["T_G"] = 0.5 * RATES**1.5
    group["T_G_err"] = 0.05 * group["T_G"]
    s1, s2 = principal_stresses(*s0)
    if (phi, eps) == ENERGY_CASE:
        group["energy_balance"] = energy_group()
    group.update({"phi": phi, "eps": eps, "length": 20.0, "n_seeds": len(run_ids),
                  "run_ids": json.dumps(run_ids), "flags": json.dumps([]),
                  "sigma_y": sigma_y, "sigma_y_err": sigma_err, "sigma1": s1,
                  "sigma1_err": 0.01, "sigma2": s2, "sigma2_err": 0.01, "fits": fits})
    return group


def build(path: Path, cases: list[tuple[float, float, float]], phase_diagram: bool,
          syy_model: str = "power") -> ResultsFile:
    rf = ResultsFile(path)
    for i, (phi, eps, err) in enumerate(cases):
        versions = {**VERSIONS, "wetgran": "0.1.1"} if i == 2 else VERSIONS
        ids = add_runs(rf, phi, eps, (1, 2), versions)
        rf.add_group(f"measurements/{key_of(phi, eps)}",
                     measurement(phi, eps, err, ids, syy_model))
    if phase_diagram:
        rf.add_group("phase_diagram", {"eq7_B": 9.43, "eq7_B_err": 0.21, "eq7_chi2": 1.7,
                                       "eq6": {"eps0.01": {"eps": 0.01, "K": 0.947,
                                                           "K_err": 0.004}}})
    return rf


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[ReportResult, Path]:
    tmp = tmp_path_factory.mktemp("report")
    build(tmp / "sweep.h5", CASES, phase_diagram=True)
    return make_report(tmp / "sweep.h5", tmp / "out"), tmp / "out"


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert float(np.ptp(image[..., :3])) > 0  # not blank


def test_figures_exist_and_are_valid_pngs(report: tuple[ReportResult, Path]) -> None:
    result, out = report
    keys = [key_of(phi, eps) for phi, eps, _ in CASES]
    expected = {f"fig1_{k}.png" for k in keys} | {f"fig2_{k}.png" for k in keys} \
        | {f"fig_ladder_{k}.png" for k in keys} \
        | {"fig3_sigma_phi.png", "fig4_sigma_eps.png", "fig5_collapse.png",
           "fig_phase_diagram.png"} \
        | {f"fig_energy_{key_of(*ENERGY_CASE)}.png"}  # 2 phi x 2 eps: the plane is drawn
    assert {f.name for f in result.figures} == expected
    assert all(f.parent == out for f in result.figures)
    for figure in result.figures:
        assert_png(figure)
    assert result.markdown == out / "report.md"


def test_report_energy_balance(report: tuple[ReportResult, Path]) -> None:
    result, out = report
    text = result.markdown.read_text(encoding="utf-8")
    section = text.split("## Energy balance")[1].split("## Phase diagram")[0]
    key = key_of(*ENERGY_CASE)
    rows = [line for line in section.splitlines() if line.startswith(f"| {key} |")]
    assert len(rows) == RATES.size
    # combined: mean of the seeds, error the seed scatter std/sqrt(2) (above the
    # combined blocking error 0.004/sqrt(2))
    assert f"| {RATES[0]:g} | 1.000 ± 0.010 | 2 | 0.990, 1.010 | — | — |" in rows[0]
    assert "| 0.9050 ± 0.0050 | 2 |" in rows[-1] and "energy_imbalance" in rows[-1]
    others = [key_of(phi, eps) for phi, eps, _ in CASES if (phi, eps) != ENERGY_CASE]
    assert f"No energy balance stored for {', '.join(others)}" in section
    assert f"fig_energy_{key}.png" in text


def test_report_table_and_eq7_comparison(report: tuple[ReportResult, Path]) -> None:
    result, _ = report
    text = result.markdown.read_text(encoding="utf-8")
    for phi, eps, err in CASES:
        sigma = eq7(phi, eps, B_TRUE)
        assert 0.01 <= err < 0.1  # two significant digits of err -> three decimals
        assert f"| {key_of(phi, eps)} | {phi:g} | {eps:g} | 20 | 2 | {sigma:.3f} ± {err:.3f} |" \
            in text
        pred, pred_err = eq7(phi, eps, 9.1), eq7(phi, eps, 1.1)
        decimals = 1 - math.floor(math.log10(pred_err))
        rows = [line for line in text.split("## Energy balance")[0].splitlines()
                if line.startswith(f"| {key_of(phi, eps)} |")]
        assert len(rows) == 2  # measurement table, then Eq. 7 table
        row = rows[1]
        assert f"| {pred:.{decimals}f} ± {pred_err:.{decimals}f} |" in row
        assert f"| {sigma / pred:.3f} |" in row
        assert f"| {(sigma - pred) / err:+.2f} |" in row
        assert f"| {(sigma - pred) / math.hypot(err, pred_err):+.2f} |" in row
    assert "exponential / power / linear" in text
    assert "Syy:no_plateau" in text


def test_report_phase_diagram_versions_and_links(report: tuple[ReportResult, Path]) -> None:
    result, _ = report
    text = result.markdown.read_text(encoding="utf-8")
    assert "From `/phase_diagram`: Eq. 7 B = 9.43 ± 0.21" in text
    assert "B used in Fig. 5: 9.43 ± 0.21 (phase_diagram" in text
    z = (9.43 - 9.1) / math.hypot(0.21, 1.1)
    assert f"= {z:+.2f}" in text
    assert "| 0.01 | 0.9470 ± 0.0040 |" in text  # K of eps = 0.01 from the file
    assert "different software versions" in text
    row = next(line for line in text.splitlines() if line.startswith("| wetgran |"))
    assert sorted(cell.strip() for cell in row.strip("|").split("|")[1:]) == ["0.1.0", "0.1.1"]
    assert "| lammps | 2025.7.22.4.0 | 2025.7.22.4.0 |" in text
    for figure in result.figures:
        assert f"[{figure.name}]({figure.name})" in text


def stub_plot(m: Any, path: Path) -> Path:
    """Stand-in for a per-measurement figure already checked in the module-scoped report."""
    path.write_bytes(PNG_SIGNATURE)
    return path


def test_report_without_phase_diagram_fits_b(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(report_module, "plot_fig2", stub_plot)  # keep the test fast
    cases = CASES[:2]  # same eps, different phi: Figs. 3 and 5 but not Fig. 4
    build(tmp_path / "m.h5", cases, phase_diagram=False, syy_model="spline")
    result = make_report(tmp_path / "m.h5", tmp_path / "out")
    names = {f.name for f in result.figures}
    assert "fig3_sigma_phi.png" in names and "fig5_collapse.png" in names
    assert "fig4_sigma_eps.png" not in names
    for figure in result.figures:
        if not figure.name.startswith("fig2_"):
            assert_png(figure)  # fig_ladder_* draws the unknown model's note
    text = result.markdown.read_text(encoding="utf-8")
    fit = fit_eq7([c[0] for c in cases], [c[1] for c in cases],
                  [eq7(c[0], c[1], B_TRUE) for c in cases], [c[2] for c in cases])
    assert fit.prefactor == pytest.approx(B_TRUE)
    assert f"B used in Fig. 5: {format_pm(fit.prefactor, fit.prefactor_err)} (fitted here" in text
    assert "No `/phase_diagram` group" in text
    assert "Syy fit curve not drawn (unknown model 'spline'" in text


def test_single_measurement_makes_only_per_measurement_figures(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(report_module, "plot_fig2", stub_plot)
    monkeypatch.setattr(report_module, "plot_ladder", stub_plot)
    monkeypatch.setattr(report_module, "plot_energy_balance", stub_plot)
    build(tmp_path / "one.h5", CASES[1:2], phase_diagram=False)
    result = make_report(tmp_path / "one.h5", tmp_path / "out")
    assert sorted(f.name for f in result.figures) == [
        "fig1_phi0.8_eps0.01_L20.png", "fig2_phi0.8_eps0.01_L20.png",
        "fig_energy_phi0.8_eps0.01_L20.png", "fig_ladder_phi0.8_eps0.01_L20.png"]
    assert "[fig2_phi0.8_eps0.01_L20.png](fig2_phi0.8_eps0.01_L20.png)" in \
        result.markdown.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("value", "error", "expected"),
    [(9.1234, 1.1, "9.1 ± 1.1"), (4.48034, 0.03, "4.480 ± 0.030"), (123.4, 12.0, "123 ± 12"),
     (0.00123, 0.5, "0.00 ± 0.50"), (1.234e-5, 1.2e-6, "(1.23 ± 0.12)e-05"),
     (2.5, math.nan, "2.5"), (math.nan, 0.1, "n/a"), (2.5, 0.0, "2.5 ± 0")],
)
def test_format_pm(value: float, error: float, expected: str) -> None:
    assert format_pm(value, error) == expected


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ResultsFileError, match="does not exist"):
        make_report(tmp_path / "nope.h5", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_foreign_files(tmp_path: Path) -> None:
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(ResultsFileError, match="not a wetgran results file"):
        make_report(tmp_path / "foreign.h5", tmp_path / "out")
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(ResultsFileError, match="corrupt or not an HDF5 file"):
        make_report(tmp_path / "text.h5", tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("empty_group", [False, True])
def test_no_measurements(tmp_path: Path, empty_group: bool) -> None:
    rf = ResultsFile(tmp_path / "runs.h5")
    add_runs(rf, 0.8, 0.01, (1,), VERSIONS)
    if empty_group:
        rf.add_group("measurements", {})
    with pytest.raises(ValueError, match=r"has no measurements: run 'wetgran measure' or "
                                         r"'wetgran sweep' first"):
        make_report(tmp_path / "runs.h5", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_velocity_profiles_from_real_runs(tmp_path: Path, tiny: dict[str, object]) -> None:
    """A real measurement with trajectory dumps gets one profile figure, read per run."""
    from wetgran.measure import StatePoint, measure
    from wetgran.report import load_measurements, read_profiles

    out = tmp_path / "m.h5"
    measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1, 2), **tiny)
    (m,) = load_measurements(out)
    profiles = read_profiles(ResultsFile(out), m)
    assert len(profiles) == 2
    for prof in profiles:
        assert prof["rate"] == pytest.approx(0.02)  # the slowest rate of the ladder
        assert len(prof["y"]) == len(prof["vx"]) >= 2 and np.all(np.isfinite(prof["vx"]))
        # sheared: the profile rises with y, as the imposed one does
        assert np.polyfit(prof["y"], prof["vx"], 1)[0] > 0
    result = make_report(out, tmp_path / "fig")
    png = tmp_path / "fig" / f"fig_profile_{m.key}.png"
    assert png in result.figures and matplotlib.image.imread(png).shape[0] > 100


def test_von_mises_ellipse_is_eq2() -> None:
    """Every point of the drawn yield surface has the von Mises stress sigma_y (Eq. 2),
    and the curve reaches the uniaxial points (sigma_y, 0) and (0, sigma_y)."""
    from wetgran.reduce.stress import von_mises  # noqa: PLC0415

    s1, s2 = report_module.von_mises_ellipse(0.3, n=721)
    np.testing.assert_allclose(von_mises(s1, s2), 0.3, rtol=1e-12)
    for point in ((0.3, 0.0), (0.0, 0.3), (-0.3, 0.0)):
        assert float(np.min(np.hypot(s1 - point[0], s2 - point[1]))) < 1e-3


def test_principal_path_is_eq1_rate_by_rate() -> None:
    """Fig. 1's points: the principal stresses of the components at each rate, with the
    errors of a pure shear state known by hand (sigma_1,2 = +-|Sxy|, error of sigma_1 =
    sqrt(e_xx^2/4 + e_yy^2/4 + e_xy^2))."""
    from wetgran.reduce.stress import YieldStress  # noqa: PLC0415
    from wetgran.results.schema import Measurement, StatePoint  # noqa: PLC0415

    nan = math.nan
    m = Measurement(point=StatePoint(0.8, 0.01, 20.0), key="k", n_seeds=2, run_ids=(),
                    seeds=(), flags=(), yield_stress=YieldStress(nan, nan, nan, nan, nan, nan),
                    rates=np.array([0.1, 0.01]),
                    curves={"Sxx": (np.array([0.0, 0.3]), np.array([0.02, 0.01])),
                            "Syy": (np.array([0.0, 0.1]), np.array([0.04, 0.01])),
                            "Sxy": (np.array([-0.2, 0.0]), np.array([0.01, 0.01]))},
                    fits={}, offsets={})
    shear, normal = report_module.principal_path(m)
    assert (shear.sigma1, shear.sigma2) == pytest.approx((0.2, -0.2))
    assert shear.sigma1_err == pytest.approx(math.sqrt(0.02**2 / 4 + 0.04**2 / 4 + 0.01**2))
    assert shear.sigma_y == pytest.approx(math.sqrt(3.0) * 0.2)
    assert (normal.sigma1, normal.sigma2) == pytest.approx((0.3, 0.1))

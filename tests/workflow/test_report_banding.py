"""Shear banding in the report (wetgran.report): the phase map's regions and onsets, the
yield stresses above the onset in Figs. 3 and 4, the velocity profiles per rate, and the
markdown section, on a synthetic phase-diagram document and one real run."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure

import wetgran.report as report_module
import wetgran.report.figures as figures
from wetgran import cli
from wetgran.analyse.banding import Banding
from wetgran.phase_data import FORMAT, FORMAT_VERSION, load_phase_json, unmeasured_banding
from wetgran.phase_data.common import clean
from wetgran.reduce.stress import YieldStress
from wetgran.report.common import scaling
from wetgran.results.schema import AboveOnset

RATES = (0.05, 0.0302, 0.0182, 0.011, 0.00663, 0.004)
ONSET = RATES[3]
SEEDS = (1, 2, 3, 4)
BANDED = {(0.5, 0.01): math.nan, (0.5, 0.05): 0.031, (0.5, 0.1): 0.042,
          (0.6, 0.01): 0.012, (0.6, 0.05): 0.027, (0.6, 0.1): 0.039}
"""Banded points and their sigma_y above the onset (NaN: fewer than three rates above)."""
MEASURED = [(0.7, 0.01), (0.7, 0.05), (0.7, 0.1), (0.8, 0.01), (0.8, 0.05), (0.8, 0.1)]
FLUID = (0.45, 0.05)
"""A point without a plateau: no yield stress, no banding."""
N_ABOVE = sum(math.isfinite(v) for v in BANDED.values())


def _banding() -> Banding:
    banded = np.zeros((len(SEEDS), len(RATES)), dtype=bool)
    banded[:, 3:] = True
    nan = np.full(banded.shape, np.nan)
    width = np.where(banded, 0.2, 0.97)
    return Banding(RATES, SEEDS, nan, nan, banded, (4,) * 6, (3,) * 6, seed_width=width)


def _point(phi: float, eps: float, *, sigma_y: float | None, flags: list[str],
           banding: dict[str, Any] | None = None, above: float | None = None) -> dict[str, Any]:
    curve = list(np.linspace(0.2, 0.1, len(RATES)))
    entry: dict[str, Any] = {
        "key": f"phi{phi:g}_eps{eps:g}_L20", "phi": phi, "eps": eps, "length": 20.0,
        "seeds": list(SEEDS), "n_seeds": 4, "run_ids": [], "sigma_y": sigma_y,
        "sigma_y_err": None if sigma_y is None else 0.05 * sigma_y, "flags": flags,
        "curves": {"rate": list(RATES), **{c: curve for c in ("Sxx", "Syy", "Sxy")}},
        "banding": banding if banding is not None else unmeasured_banding(SEEDS, RATES),
        "sigma_y_above_onset": None, "sigma_y_above_onset_err": None, "above_onset": None}
    if above is not None:
        ao = AboveOnset(ONSET, RATES[:3], {}, {},
                        YieldStress(above, 0.1 * above, *(math.nan,) * 4))
        entry.update(above_onset=clean(ao.to_json()),
                     sigma_y_above_onset=None if math.isnan(above) else above,
                     sigma_y_above_onset_err=None if math.isnan(above) else 0.1 * above)
    return entry


def synthetic_document() -> dict[str, Any]:
    b = clean(_banding().to_json())
    points = [_point(p, e, sigma_y=None, flags=["shear_banding"], banding=b, above=v)
              for (p, e), v in BANDED.items()]
    points += [_point(p, e, sigma_y=0.3 * math.sqrt(e) * p**3, flags=[]) for p, e in MEASURED]
    points.append(_point(*FLUID, sigma_y=None, flags=["Sxy:no_plateau"]))
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "points": points}


@pytest.fixture(scope="module")
def document(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("banding_report") / "phase.json"
    path.write_text(json.dumps(synthetic_document(), allow_nan=False))
    return path


def _open_above_onset(fig: Figure) -> list[Any]:
    return [line for ax in fig.axes for line in ax.get_lines()
            if line.get_gid() == figures.ABOVE_ONSET_GID and line.get_mfc() == "white"]


def _saved(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """Keep every figure the report saves."""
    kept: list[Figure] = []
    real = figures._save

    def keep(fig: Figure, path: Path) -> Path:
        kept.append(fig)
        return real(fig, path)

    monkeypatch.setattr(figures, "_save", keep)
    return kept


def test_the_loader_reads_both_forms_of_banding(document: Path) -> None:
    ms = {(m.phi, m.eps): m for m in load_phase_json(document).measurements}
    banded = ms[(0.5, 0.05)]
    assert banded.banding is not None and banded.banding.onset_rate == ONSET
    assert banded.banding.width[3] == pytest.approx(0.2)
    assert banded.sigma_y_above_onset == pytest.approx(0.031)
    assert math.isnan(ms[(0.5, 0.01)].sigma_y_above_onset)
    assert ms[(0.5, 0.01)].above_onset.onset_rate == ONSET
    # null banding fields (a point measured before the per-frame profiles): None
    assert ms[(0.7, 0.05)].banding is None and ms[(0.7, 0.05)].above_onset is None


@pytest.mark.parametrize(("plot", "name"), [(figures.plot_sigma_phi, "fig3"),
                                            (figures.plot_sigma_eps, "fig4")])
def test_figs_3_and_4_draw_the_values_above_the_onset_open(
        plot: Any, name: str, document: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    kept = _saved(monkeypatch)
    ms = load_phase_json(document).measurements
    plot(scaling(ms, None), tmp_path / f"{name}.png")
    (fig,) = kept
    main, inset = fig.axes[:2]
    for ax in (main, inset):  # one open marker per point with a value above its onset
        assert len([ln for ln in _open_above_onset(fig) if ln.axes is ax]) == N_ABOVE
    labels = main.get_legend_handles_labels()[1]
    assert figures.ABOVE_ONSET_LABEL in labels
    assert "above the banding onset" in figures.ABOVE_ONSET_LABEL
    if name == "fig4":  # phi = 0.6 has no sigma_y: drawn by its values above the onset
        assert "φ = 0.6" in labels and "φ = 0.5" in labels
        assert main.get_xlabel().startswith("capillary bridge energy")
    else:
        assert main.get_xlabel() == "packing fraction φ"


def test_the_phase_map_has_three_regions_and_the_onsets(
        document: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    kept = _saved(monkeypatch)
    ms = load_phase_json(document).measurements
    assert {figures.point_region(m) for m in ms} == set(figures.REGIONS)
    figures.plot_phase_map(ms, tmp_path / "map.png")
    (fig,) = kept
    ax = fig.axes[0]
    onsets = [t for t in ax.texts if t.get_gid() == figures.ONSET_GID]
    assert len(onsets) == len(BANDED)
    assert sum(t.get_text().startswith(f"onset {ONSET:g}/τ") for t in onsets) == len(BANDED)
    assert sum("σ_y above" in t.get_text() for t in onsets) == N_ABOVE
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    for _, label in figures.REGIONS.values():
        assert f"region: {label}" in labels
    assert ax.get_xlabel() == "packing fraction φ" and "varepsilon" in ax.get_ylabel()
    # the shading: the region of each point at the point itself
    (mesh,) = ax.collections[:1]
    assert sorted(set(np.asarray(mesh.get_array()).ravel().astype(int))) == [0, 1, 2]


def test_the_markdown_lists_the_banded_points(document: Path, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    def stub(m: Any, path: Path) -> Path:
        path.write_bytes(b"")
        return path

    for name in ("plot_fig1", "plot_fig2", "plot_ladder"):
        monkeypatch.setattr(report_module, name, stub)
    text = report_module.make_report(document, tmp_path / "out").markdown.read_text()
    section = text.split("## Shear banding")[1].split("\n## ")[0]
    assert "6 point(s) flagged `shear_banding`" in section
    assert "| phi0.5_eps0.05_L20 | 0.5 | 0.05 | binomial | 0.011 | 4 of 4 | 0.2 ± 0 |" \
        in section
    assert "0.0310 ± 0.0031 |" in section
    assert "| phi0.5_eps0.01_L20 |" in section and "none (fewer than 3 rates" in section
    assert "phi0.7_eps0.05" not in section


def test_velocity_profiles_per_rate_of_a_real_run(tmp_path: Path, tiny: dict[str, object],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from wetgran.measure import StatePoint, measure
    from wetgran.storage import ResultsFile

    out = tmp_path / "real.h5"
    m = measure(StatePoint(0.8, 0.01, 6.0), out, seeds=(1, 2), **{**tiny, "dump_frames": 40})
    profiles = figures.read_rate_profiles(ResultsFile(out), m)
    assert [p["rate"] for p in profiles] == sorted(m.rates, reverse=True)
    assert all(p["seed"] == 1 and 0.3 < p["width"] <= 1.05 for p in profiles)
    assert figures.read_rate_profiles(ResultsFile(out), m, seed=2)[0]["seed"] == 2
    assert figures.read_rate_profiles(ResultsFile(out), m, seed=7) == []
    kept = _saved(monkeypatch)
    for name in ("plot_fig1", "plot_fig2", "plot_ladder", "plot_profiles"):
        monkeypatch.setattr(report_module, name, lambda m, *a: a[-1])
    assert cli.main(["report", str(out), "--outdir", str(tmp_path / "rep"),
                     "--profiles", str(out)]) == 0
    path = tmp_path / "rep" / f"fig_rate_profiles_{m.key}.png"
    assert path.read_bytes()[:4] == b"\x89PNG"
    (ax,) = kept[-1].axes
    lines = ax.get_lines()
    assert lines[0].get_linestyle() == "--" and lines[0].get_label() == "imposed shear"
    assert len(lines) == 1 + len(m.rates)
    assert all(ln.get_label().startswith("γ̇ = ") for ln in lines[1:])
    assert ax.get_xlabel() == r"$y / L_y$" and "dot\\gamma L_y" in ax.get_ylabel()


def test_a_missing_profiles_file_is_one_line(document: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("plot_fig1", "plot_fig2", "plot_ladder"):
        monkeypatch.setattr(report_module, name, lambda m, p: p)
    code = cli.main(["report", str(document), "--outdir", str(tmp_path / "r"),
                     "--profiles", str(tmp_path / "missing.h5")])
    err = capsys.readouterr().err.strip()
    assert code != 0 and "missing.h5" in err and len(err.splitlines()) == 1

"""The yield stress above the banding onset, and the turnover flag, on stored runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wetgran.analyse.banding import FRAME_COUNT, FRAME_STRAIN, FRAME_VX
from wetgran.flags import ABOVE_ONSET, SHEAR_BANDING
from wetgran.orchestrate.aggregate import aggregate, component_offsets
from wetgran.params import LadderParams, RunParams, SystemParams
from wetgran.phase_data.export import build_document
from wetgran.reduce.stress import turnover, von_mises_from_components, yield_stress
from wetgran.results.schema import Measurement, StatePoint
from wetgran.storage import ResultsFile

RATES = np.geomspace(0.05, 0.0005, 8)
POINT = StatePoint(0.6, 0.05, 10.0)
NBINS, LY, N_FRAMES = 8, 10.0, 40
Y = (np.arange(NBINS) + 0.5) * LY / NBINS
SEEDS = (1, 2, 3, 4)


def _profile(rng: np.random.Generator, rate: float, plug: bool) -> dict[str, object]:
    """Per-frame profiles of one rate: the imposed line, or two blocks (a band)."""
    line = np.where(Y < LY / 2, 0.0, rate * LY) if plug else rate * Y
    vx = line + rng.normal(0.0, 0.01 * rate * LY, (N_FRAMES, NBINS))
    return {"y": Y, "rate": rate, FRAME_VX: vx, FRAME_COUNT: np.full((N_FRAMES, NBINS), 50.0),
            FRAME_STRAIN: np.linspace(0.0, 1.0, N_FRAMES), "banded": plug,
            "max_deviation": 0.0}


def _store(out: Path, sxy: np.ndarray, banded_from: int | None) -> list[RunParams]:
    """Four seeds of Sxx, Syy, Sxy curves; every seed bands at rates ``banded_from`` on."""
    ladder = LadderParams(rates=tuple(RATES), strain_per_rate=1.0, sample_every=10,
                          transient_strain=0.1)
    rf, runs = ResultsFile(out), []
    rng = np.random.default_rng(7)
    for seed in SEEDS:
        p = RunParams(system=SystemParams(phi=POINT.phi, length=POINT.length, seed=seed),
                      ladder=ladder)
        summary: dict[str, object] = {"rate": RATES, "rupture_rate": RATES,
                                      "start_index": np.zeros(RATES.size)}
        curves = {"Sxx": 0.1 + 2 * RATES, "Syy": 0.09 + 2 * RATES, "Sxy": sxy,
                  "T_G": RATES, "z_bridge": np.full(RATES.size, 3.0)}
        for name, values in curves.items():
            summary[name] = values + rng.normal(0, 1e-3, RATES.size)
            summary[f"{name}_err"] = np.full(RATES.size, 1e-3)
        profile = {f"rate{k:02d}": _profile(rng, float(r), banded_from is not None
                                            and k >= banded_from)
                   for k, r in enumerate(RATES)}
        rf.add_run(p.run_id, p.to_dict(), {"summary": summary, "n_atoms": 400,
                                           "phi_realised": POINT.phi, "profile": profile})
        runs.append(p)
    return runs


def _measure(tmp_path: Path, sxy: np.ndarray, banded_from: int | None) -> Measurement:
    runs = _store(tmp_path / "s.h5", sxy, banded_from)
    return aggregate(POINT, runs, ResultsFile(tmp_path / "s.h5"), n_boot=50)


def test_a_banded_point_gets_the_stress_above_its_onset(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=5)
    assert m.banding is not None and m.banding.onset_rate == RATES[5]
    assert SHEAR_BANDING in m.flags and ABOVE_ONSET in m.flags
    assert math.isnan(m.sigma_y)  # withheld for a banded point
    a = m.above_onset
    assert a is not None and a.rates == tuple(RATES[:5])
    # the same fits and bootstrap as a whole ladder, on the five rates above the onset
    rf = ResultsFile(tmp_path / "s.h5")
    stored = [rf.read_run(r)["data"]["summary"] for r in m.run_ids]
    per_seed = {c: np.array([s[c] for s in stored])[:, :5] for c in ("Sxx", "Syy", "Sxy")}
    per_err = {c: np.array([s[f"{c}_err"] for s in stored])[:, :5] for c in per_seed}
    curves = {c: (m.curves[c][0][:5], m.curves[c][1][:5]) for c in per_seed}
    _, offsets, _ = component_offsets(RATES[:5], curves, per_seed, per_err, n_boot=50,
                                      rng_seed=12345)
    assert a.yield_stress == yield_stress(offsets)
    assert m.sigma_y_above_onset == pytest.approx(
        von_mises_from_components(0.1, 0.09, -0.04), abs=4 * m.sigma_y_above_onset_err)
    assert m.sigma_y_above_onset_err > 0


def test_three_rates_above_the_onset_suffice(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=3)
    assert m.above_onset is not None and m.above_onset.rates == tuple(RATES[:3])
    assert ABOVE_ONSET in m.flags and math.isfinite(m.sigma_y_above_onset)


def test_fewer_than_three_rates_above_the_onset_give_none(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=2)
    assert m.banding is not None and m.banding.onset_rate == RATES[2]
    assert SHEAR_BANDING in m.flags and ABOVE_ONSET not in m.flags
    assert m.above_onset is not None and m.above_onset.rates == tuple(RATES[:2])
    assert math.isnan(m.sigma_y_above_onset) and math.isnan(m.sigma_y_above_onset_err)
    out = m.to_json()
    assert out["sigma_y_above_onset"] is None and out["sigma_y_above_onset_err"] is None


def test_a_point_that_does_not_band_has_no_stress_above_an_onset(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=None)
    assert m.above_onset is None and ABOVE_ONSET not in m.flags
    assert math.isfinite(m.sigma_y) and math.isnan(m.sigma_y_above_onset)
    assert "sigma_y_above_onset" not in m.to_json()


def test_the_stress_above_the_onset_is_stored_and_exported(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=5)
    rf = ResultsFile(tmp_path / "s.h5")
    rf.add_group(f"measurements/{m.key}", m.to_tree())
    back = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"),
                                 tmp_path / "s.h5")
    assert back.above_onset == m.above_onset
    assert Measurement.from_json(json.loads(json.dumps(m.to_json()))).above_onset == m.above_onset
    (point,) = build_document([tmp_path / "s.h5"])["points"]
    assert point["sigma_y"] is None
    assert point["sigma_y_above_onset"] == m.sigma_y_above_onset
    assert point["sigma_y_above_onset_err"] == m.sigma_y_above_onset_err
    assert point["banding"]["onset_rate"] == RATES[5]
    assert point["banding"]["seeds"] == list(SEEDS)
    assert point["banding"]["seeds_banded"] == [0] * 5 + [4] * 3


def test_a_file_without_the_group_reads_as_nan(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=5)
    tree = m.to_tree()
    del tree["above_onset"]
    rf = ResultsFile(tmp_path / "s.h5")
    rf.add_group(f"measurements/{m.key}", tree)
    back = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"),
                                 tmp_path / "s.h5")
    assert back.above_onset is None and math.isnan(back.sigma_y_above_onset)
    (point,) = build_document([tmp_path / "s.h5"])["points"]
    assert point["sigma_y_above_onset"] is None and point["above_onset"] is None


# ------------------------------------------------------------------ turnover

@pytest.mark.parametrize(("tail", "expected"), [
    ((0.050, 0.046, 0.040), True),     # falls faster and faster, 0.01 >> 2 * 0.0014
    ((0.050, 0.043, 0.040), False),    # falls but levels off: the approach to a plateau
    ((0.050, 0.051, 0.040), False),    # not monotone
    ((0.050, 0.0496, 0.049), False),   # monotone, accelerating, but within the errors
    ((0.040, 0.045, 0.050), False),    # grows: no turnover
])
def test_turnover_rule(tail: tuple[float, float, float], expected: bool) -> None:
    values = -np.array([0.08, 0.06, *tail])
    assert turnover(RATES[:5], values, np.full(5, 1e-3)) is expected


def test_turnover_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="n_last = 2 is below 3"):
        turnover(RATES, RATES, RATES, n_last=2)
    with pytest.raises(ValueError, match="rates, values and errors have 8, 7 and 8"):
        turnover(RATES, RATES[:7], RATES)


def _weakening() -> np.ndarray:
    sxy = -0.04 - 3 * RATES
    sxy[-3:] = (-0.038, -0.033, -0.024)
    return sxy


@pytest.mark.parametrize(("banded_from", "flagged"), [(None, True), (5, False)])
def test_turnover_flag_on_stored_runs(tmp_path: Path, banded_from: int | None,
                                      flagged: bool) -> None:
    m = _measure(tmp_path, _weakening(), banded_from)
    assert ("Sxy:turnover" in m.flags) is flagged


def test_a_plateau_is_no_turnover(tmp_path: Path) -> None:
    m = _measure(tmp_path, -0.04 - 3 * RATES, banded_from=None)
    assert not any("turnover" in f for f in m.flags)


def test_a_slight_weakening_on_a_plateau_is_no_turnover(tmp_path: Path) -> None:
    """The rule's three-rate tail alone fires, but the S_xy fit finds its plateau: the
    flag needs ``Sxy:no_plateau`` too (the weakening is within the plateau's noise)."""
    sxy = -0.10 - 3 * RATES
    sxy[-3:] = (-0.1005, -0.1000, -0.0985)
    values = np.abs(sxy)
    assert turnover(RATES, values, np.full(RATES.size, 5e-4))
    m = _measure(tmp_path, sxy, banded_from=None)
    assert "Sxy:no_plateau" not in m.all_flags
    assert not any("turnover" in f for f in m.flags)

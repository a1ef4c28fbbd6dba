"""The one schema of what is stored: each layout read back and written again is the same.

A real measurement (tiny LAMMPS runs) goes ``tree -> object -> tree`` and ``json ->
object -> json`` unchanged, and so do a measurement whose every run failed, a stored
group with entries beyond the schema (a target-mode measurement) and every point of the
published phase-diagram document.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tiny_setup import TINY_INTEGRATION, TINY_LADDER, TINY_MODEL
from wetgran.orchestrate.aggregate import aggregate
from wetgran.orchestrate.measure import measure, run_params
from wetgran.phase_data import load_phase_json
from wetgran.results.schema import Measurement, PhaseDiagram, StatePoint
from wetgran.storage import ResultsFile

DOC = Path(__file__).resolve().parents[2] / "docs" / "data" / "phase_diagram.json"
POINT = StatePoint(0.8, 0.01, 6.0)


def _same(a: Any, b: Any, where: str = "") -> None:
    """``a`` and ``b`` are the same tree: keys, types and every number to the bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (where, sorted(a), sorted(b))
        for k in a:
            _same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    else:
        assert type(a) is type(b), (where, a, b)
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), (where,
                                                                                      a, b)


def _tree_round_trip(rf: ResultsFile, key: str) -> None:
    """``/measurements/<key>`` read, built, written as ``<key>_again`` and read again."""
    tree = rf.read_group(f"measurements/{key}")
    m = Measurement.from_tree(key, tree, rf.path)
    rf.add_group(f"measurements/{key}_again", m.to_tree(), overwrite=True)
    _same(tree, rf.read_group(f"measurements/{key}_again"))


def _json_round_trip(m: Measurement) -> None:
    text = json.dumps(m.to_json())
    assert json.dumps(Measurement.from_json(json.loads(text)).to_json()) == text


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> dict[int, tuple[Path, Measurement]]:
    """Real measurements of two seeds, without (0) and with (5) trajectory frames."""
    out = {}
    for frames in (0, 5):
        path = tmp_path_factory.mktemp("schema") / f"m{frames}.h5"
        m = measure(POINT, path, seeds=(1, 2), ladder=TINY_LADDER, model=TINY_MODEL,
                    integration=TINY_INTEGRATION, dump_frames=frames, n_boot=50)
        out[frames] = (path, m)
    return out


@pytest.mark.parametrize("frames", [0, 5])
def test_a_real_measurement_round_trips(measured: dict[int, tuple[Path, Measurement]],
                                        frames: int) -> None:
    path, m = measured[frames]
    rf = ResultsFile(path)
    _tree_round_trip(rf, m.key)
    _json_round_trip(m)
    back = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"), path)
    assert (back.key, back.n_seeds, back.seeds, back.run_ids) == (m.key, 2, m.seeds, m.run_ids)
    assert back.offsets == m.offsets or frames == 5  # banded: NaN offsets compare unequal
    assert [b.ratio for b in back.energy_balance] == [b.ratio for b in m.energy_balance]


def test_the_producer_and_the_reader_agree(measured: dict[int, tuple[Path, Measurement]]
                                           ) -> None:
    """What the report reads of a stored measurement is what the measurement had."""
    path, m = measured[0]
    back = Measurement.from_tree(m.key, ResultsFile(path).read_group(f"measurements/{m.key}"),
                                 path)
    assert math.isfinite(m.sigma_y) and back.sigma_y == m.sigma_y
    assert back.stress == m.yield_stress and back.label == m.label
    for c, fit in m.fits.items():
        stored = back.fits[c]
        assert (stored.model, stored.offset, stored.offset_err, stored.fit_offset_err) == (
            fit.model, m.offsets[c][0], m.offsets[c][1], fit.fit_offset_err)
        assert math.isfinite(fit.fit_offset) and math.isnan(stored.fit_offset)  # not stored
    for name, (mean, err) in m.curves.items():
        assert np.array_equal(back.values[name], mean)
        assert np.array_equal(back.errors[name], err)


def test_a_measurement_without_a_finished_run_round_trips(tmp_path: Path) -> None:
    """Every run failed: offsets (NaN) but no fits, the failed runs kept."""
    rf = ResultsFile(tmp_path / "f.h5")
    runs = [run_params(POINT, s, TINY_LADDER, TINY_MODEL, TINY_INTEGRATION) for s in (1, 2)]
    for p in runs:
        rf.add_run(p.run_id, p.to_dict(), {
            "status": "failed", "n_atoms": 40, "phi_realised": 0.8,
            "failure": {"check": "overlap", "reason": "max overlap 0.2 > 0.1", "step": 100,
                        "rate": 0.1}})
    m = aggregate(POINT, runs, rf)
    assert not m.fits and sorted(m.offsets) == ["Sxx", "Sxy", "Syy"]
    rf.add_group(f"measurements/{m.key}", m.to_tree())
    _tree_round_trip(rf, m.key)
    _json_round_trip(m)
    back = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"), rf.path)
    assert back.failed_runs == m.failed_runs and len(back.failed_runs) == 2


def test_entries_beyond_the_schema_are_kept(measured: dict[int, tuple[Path, Measurement]],
                                            tmp_path: Path) -> None:
    """A target-mode group holds the error split too: read back and written again."""
    _, m = measured[0]
    rf = ResultsFile(tmp_path / "t.h5")
    tree = m.to_tree() | {"sigma_y_err": 0.5, "sigma_y_stat_err": 0.25, "systematics": "count"}
    rf.add_group(f"measurements/{m.key}", tree)
    back = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"), rf.path)
    assert back.sigma_y_err == 0.5
    assert dict(back.stored) == {"sigma_y_stat_err": 0.25, "systematics": "count"}
    _tree_round_trip(rf, m.key)


def test_the_published_points_round_trip() -> None:
    """Every point of the published document: object -> tree -> object the same, and the
    energy balance recombined from the per-seed ratios equal to the exported one."""
    doc = json.loads(DOC.read_text())
    loaded = {m.key: m for m in load_phase_json(DOC).measurements}
    assert len(loaded) == len(doc["points"])
    for entry in doc["points"]:
        m = loaded[entry["key"]]
        assert m.seeds == tuple(entry["seeds"]) and m.n_seeds == entry["n_seeds"]
        again = Measurement.from_tree(m.key, m.to_tree(), DOC)
        _same(again.to_tree(), m.to_tree())
        eb = entry["energy_balance"]
        if eb is not None:
            assert [b.ratio for b in m.energy_balance] == eb["ratio"]
            assert [b.error for b in m.energy_balance] == eb["error"]
        for c, fit in entry["fits"].items():
            assert m.fits[c].model == fit["model"]
            got = [m.fits[c].offset, m.fits[c].offset_err, m.fits[c].fit_offset_err]
            want = [fit[n] for n in ("offset", "offset_err", "fit_offset_err")]
            assert np.array_equal(got, np.array(want, dtype=float), equal_nan=True)


@pytest.mark.parametrize("tree", [
    {"eq6": {"eps0.01": {"eps": 0.01, "K": 1.5, "K_err": 0.25}},
     "eq7_B": 9.0, "eq7_B_err": 1.0, "eq7_chi2": 2.0},
    {"eq6": {"eps0.01": {"eps": 0.01, "K": 1.5, "K_err": 0.25}}},
])
def test_the_phase_diagram_round_trips(tree: dict[str, Any]) -> None:
    pd = PhaseDiagram.from_tree(tree)
    assert pd.to_tree() == tree
    assert pd.K_for(0.01) == (1.5, 0.25)


def test_a_measurement_with_a_failed_run_keeps_its_fits_without_offsets(
        measured: dict[int, tuple[Path, Measurement]], tmp_path: Path) -> None:
    """Two finished runs and a failed one: the fits of the two, every offset NaN."""
    path, m = measured[0]
    copy = tmp_path / "mixed.h5"
    copy.write_bytes(path.read_bytes())
    rf = ResultsFile(copy)
    runs = [run_params(POINT, s, TINY_LADDER, TINY_MODEL, TINY_INTEGRATION) for s in (1, 2, 3)]
    rf.add_run(runs[2].run_id, runs[2].to_dict(), {
        "status": "failed", "n_atoms": 40, "phi_realised": 0.8,
        "failure": {"check": "overlap", "reason": "max overlap 0.2 > 0.1", "step": 100,
                    "rate": 0.1}})
    mixed = aggregate(POINT, runs, rf, n_boot=50)
    assert sorted(mixed.fits) == sorted(m.fits) and mixed.n_seeds == 3
    assert all(math.isnan(f.offset) and math.isnan(f.offset_err) for f in mixed.fits.values())
    rf.add_group(f"measurements/{mixed.key}", mixed.to_tree(), overwrite=True)
    _tree_round_trip(rf, mixed.key)
    _json_round_trip(mixed)


@pytest.mark.parametrize("ranks", [1, 2, 8])
def test_run_info_round_trip(ranks: int) -> None:
    """RunInfo -> to_tree -> from_tree is the same RunInfo; a stored run without
    ``data/ranks`` (written before it was stored) ran on 1 rank."""
    from wetgran.results.schema import RunInfo

    info = RunInfo("0123456789abcdef", {"lammps": "x"}, "2024-01-01T00:00:00+00:00", ranks)
    assert RunInfo.from_tree(info.to_tree()) == info
    old = {"versions": {"lammps": "x"}, "finished_utc": info.finished_utc, "data": {}}
    assert RunInfo.from_tree(old, info.run_id).ranks == 1

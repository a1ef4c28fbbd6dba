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
    pipeline,
    reduce_rows,
    shipped_error_model,
    studies,
    table_rows,
    write_error_model,
)
from wetgran.calibration.studies import Study
from wetgran.cli import main
from wetgran.target import ErrorModel, load_error_model

TABLE = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "bench_calibration.json"
"""The stored table of the calibration that the shipped error model was reduced from."""
PROVENANCE = ("source",)
"""Keys of the error model that name how and when it was reduced, not what it holds."""


def _study(name: str) -> Study:
    return next(s for s in studies() if s.name == name)


def _row(name: str, sigma_y: float, err: float, *, failed: int = 0) -> dict[str, Any]:
    """A study row as :func:`wetgran.calibration.reduce_study` makes it (CPU time 1 s per
    1e6 atom-steps)."""
    s = _study(name)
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
    assert sum(r is not None for r in cal.rows.values()) == 82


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
    assert "82 of 85 studies reduced" in out and "ref_quick_0.8_0.01" in out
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
    shipped = tmp_path / "shipped.json"
    shipped.write_text("the shipped model\n")
    monkeypatch.setattr(pipeline, "shipped_error_model", lambda: shipped)
    with pytest.raises(ValueError, match=r"'.*shipped\.json' is the error model shipped with "
                                         r"wetgran, which is written only when named with "
                                         r"--model-out"):
        calibrate(tmp_path / "none.h5", shipped, reduce_only=True, rows_from=TABLE)
    with pytest.raises(ValueError, match="shipped with wetgran"):
        write_error_model({"format": "x"}, shipped)
    assert shipped.read_text() == "the shipped model\n"
    argv = _stored(tmp_path)
    argv[argv.index("--model-out") + 1] = str(shipped)
    assert main(argv) == 0
    assert load_error_model(shipped).measured


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "the shipped model is written only when named with --model-out" in out


def test_the_default_model_out_is_not_the_shipped_model() -> None:
    assert not pipeline.is_shipped(Path("wetgran-error-model.json"))
    assert pipeline.is_shipped(shipped_error_model())

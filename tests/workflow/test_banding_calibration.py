"""The calibration of the shear-banding detector (wetgran.analyse.banding_calibration):
the package's summary agrees with the benchmark's results, its bounds, and the
``banding_detector`` record of the export."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

from wetgran.analyse import banding
from wetgran.analyse.banding_calibration import (
    CALIBRATION_FORMAT,
    SETTINGS,
    calibration_summary,
    detector_record,
    load_calibration,
    lower_bound,
    upper_bound,
)

ROOT = Path(__file__).parents[2]
BENCH = ROOT / "benchmarks" / "results" / "bench_banding.json"


@pytest.fixture(scope="module")
def bench() -> dict[str, Any]:
    return json.loads(BENCH.read_text())


def test_the_package_summary_agrees_with_the_benchmark(bench: dict[str, Any]) -> None:
    assert load_calibration() == json.loads(json.dumps(calibration_summary(bench)))


def test_the_summary_counts_the_cases(bench: dict[str, Any]) -> None:
    cal = calibration_summary(bench)
    fp, det = cal["false_positive_rate"], cal["detection_rate"]
    assert cal["format"] == CALIBRATION_FORMAT and cal["benchmark"] == "benchmarks/bench_banding.py"
    assert (fp["k"], fp["n"], fp["lengths"], fp["points_banded"], fp["points"]) == \
        (3, 300, [6.0, 10.0, 20.0, 40.0], 0, 4)
    # the 3 false seed-rates are all at L = 40 (3 of 36), none at L <= 20 (0 of 264)
    assert [c["seed_rate_banded"] for c in fp["cases"]] == [0, 0, 0, 3]
    assert 0.01 < fp["upper_95"] < 0.03
    assert (det["k"], det["n"], det["lengths"], det["points_banded"]) == (47, 72, [10.0, 20.0], 4)
    assert det["fraction"] == pytest.approx(47 / 72) and 0.5 < det["lower_95"] < 47 / 72
    assert {c["case"] for c in det["cases"]} == {"band45", "band50"}
    assert all(c["command"].startswith("wetgran measure --phi 0.8 --eps 0.01")
               for c in fp["cases"])
    assert len(cal["commands"]) == 4 and all("bench_banding.py" in c for c in cal["commands"])


@pytest.mark.parametrize(("k", "n", "upper", "lower"), [
    (0, 264, 1 - 0.05 ** (1 / 264), 0.0),
    (10, 10, 1.0, 0.05 ** (1 / 10)),
    (0, 0, None, None),
])
def test_the_one_sided_bounds(k: int, n: int, upper: float | None,
                              lower: float | None) -> None:
    assert upper_bound(k, n) == pytest.approx(upper)
    assert lower_bound(k, n) == pytest.approx(lower)


def test_a_bound_brackets_the_rate() -> None:
    assert lower_bound(47, 72) < 47 / 72 < upper_bound(47, 72)


def test_the_record_holds_the_settings_and_the_rates() -> None:
    rec = detector_record()
    assert (rec["statistic"], rec["alpha"], rec["amplitude_scale"], rec["null_rate"],
            rec["point_alpha"], rec["width_share"]) == (
        banding.STATISTIC, banding.ALPHA, banding.AMPLITUDE_SCALE, banding.NULL_RATE,
        banding.POINT_ALPHA, banding.WIDTH_SHARE)
    assert rec["calibration_applies"] is True
    assert rec["calibration"]["resource"] == "wetgran/data/banding_calibration.json"
    assert rec["false_positive_rate"]["upper_95"] < rec["null_rate"]
    assert rec["detection_rate"]["k"] == 47
    json.dumps(rec, allow_nan=False)  # strict JSON


def test_a_calibration_of_other_settings_does_not_apply() -> None:
    cal = copy.deepcopy(load_calibration())
    cal["alpha"] = 0.1
    rec = detector_record(cal)
    assert rec["calibration_applies"] is False and rec["alpha"] == banding.ALPHA


def test_lengths_of_different_settings_are_refused(bench: dict[str, Any]) -> None:
    other = copy.deepcopy(bench)
    other["lengths"]["L20"]["amplitude_scale"] = 2.0
    with pytest.raises(ValueError, match=r"lengths L20 were measured with settings .*"
                                         r"'amplitude_scale': 2\.0.*rerun"):
        calibration_summary(other)
    with pytest.raises(ValueError, match=r"hold no 'lengths': run 'python benchmarks/bench"):
        calibration_summary({})


def test_the_settings_are_those_of_the_benchmark(bench: dict[str, Any]) -> None:
    for entry in bench["lengths"].values():
        assert {s: entry[s] for s in SETTINGS} == {s: load_calibration()[s] for s in SETTINGS}
    assert not math.isnan(load_calibration()["false_positive_rate"]["upper_95"])

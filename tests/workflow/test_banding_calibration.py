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
    NullRate,
    calibration_summary,
    detector_record,
    load_calibration,
    lower_bound,
    null_rate_at,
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
        (12, 372, [6.0, 10.0, 20.0, 40.0, 80.0], 2, 8)
    # no false seed-rate at L <= 20 (0 of 264); 3 of 72 at L = 40, 9 of 36 at L = 80,
    # where the two points band by the base null rate
    assert [c["seed_rate_banded"] for c in fp["cases"]] == [0, 0, 0, 3, 0, 0, 4, 5]
    assert [c["point_bands"] for c in fp["cases"]] == [False] * 6 + [True] * 2
    assert 12 / 372 < fp["upper_95"] < 0.06
    assert (det["k"], det["n"], det["lengths"], det["points_banded"]) == (47, 72, [10.0, 20.0], 4)
    assert det["fraction"] == pytest.approx(47 / 72) and 0.5 < det["lower_95"] < 47 / 72
    assert {c["case"] for c in det["cases"]} == {"band45", "band50"}
    assert all(c["command"].startswith(("wetgran measure --phi 0.8 --eps 0.01",
                                        "wetgran measure --phi 0.82 --eps 0.01"))
               for c in fp["cases"])
    # the large boxes are the reference model's, on 2 ranks per run at L = 80
    assert all("--integrator gear --C 300 --dt 0.001" in c["command"]
               for c in fp["cases"][4:])
    assert all("--ranks-per-run 2 --jobs 1" in c["command"] for c in fp["cases"][6:])
    assert len(cal["commands"]) == 5 and all("bench_banding.py" in c for c in cal["commands"])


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
    # the base null rate bounds the false positives of the boxes up to L = 20
    small = [e for e in rec["false_positive_by_length"] if e["length"] <= 20]
    assert len(small) == 3 and all(e["upper_95"] < rec["null_rate"] for e in small)
    assert rec["false_positive_by_length"] == load_calibration()["false_positive_by_length"]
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


def test_the_null_rate_by_length(bench: dict[str, Any]) -> None:
    table = {e["length"]: e for e in calibration_summary(bench)["false_positive_by_length"]}
    assert sorted(table) == [6.0, 10.0, 20.0, 40.0, 80.0]
    for length in (6.0, 10.0, 20.0):  # no false positive: the base rate
        assert table[length]["k"] == 0 and table[length]["null_rate"] == banding.NULL_RATE
        assert table[length]["upper_95"] < banding.NULL_RATE
    at40 = table[40.0]
    assert at40["cases"] == ["dense", "ref80", "ref82"] and (at40["k"], at40["n"]) == (3, 72)
    # 2 of the 12 seeds band at one rate: more than the pooled bound
    assert at40["largest_rate_fraction"] == pytest.approx(2 / 12)
    assert at40["largest_rate_fraction"] > at40["upper_95"]
    assert at40["null_rate"] == at40["largest_rate_fraction"]
    # at L = 80 the false positives gather at the slow rates (5 of 6 seeds at 0.004):
    # no count of banded seeds decides a point of the study's 3 seeds, nor of 12
    at80 = table[80.0]
    assert [r["seeds_banded"] for r in at80["per_rate"]] == [0, 0, 0, 1, 3, 5]
    assert at80["null_rate"] == pytest.approx(5 / 6)
    level = banding.POINT_ALPHA / len(at80["per_rate"])
    assert banding.critical_count(3, at80["null_rate"], level) is None
    assert banding.critical_count(12, at80["null_rate"], level) is None
    for e in table.values():  # the per-rate counts add up to the pooled ones
        assert sum(r["seeds_banded"] for r in e["per_rate"]) == e["k"]
        assert e["null_rate"] == max(banding.NULL_RATE, e["upper_95"],
                                     e["largest_rate_fraction"])


@pytest.mark.parametrize(("length", "source", "extrapolated"), [
    (4.0, 6.0, False), (6.0, 6.0, False), (15.0, 20.0, False), (20.0, 20.0, False),
    (20.5, 40.0, False), (40.0, 40.0, False), (80.0, 80.0, False), (120.0, 80.0, True)])
def test_a_box_takes_the_null_rate_of_the_next_calibrated_length(
        length: float, source: float, extrapolated: bool) -> None:
    rate = null_rate_at(length)
    table = {e["length"]: e["null_rate"] for e in load_calibration()["false_positive_by_length"]}
    assert (rate.length, rate.extrapolated, rate.calibrated) == (source, extrapolated, True)
    assert rate.value == table[source] and 0 < rate.value <= 1


def test_the_null_rate_grows_with_the_box() -> None:
    values = [null_rate_at(length).value for length in (6.0, 10.0, 20.0, 40.0, 80.0)]
    assert values == sorted(values) and values[0] == banding.NULL_RATE < values[-1]


def test_3d_and_an_old_calibration_take_the_base_rate() -> None:
    rate = null_rate_at(8.0, dimension=3)
    assert (rate.value, rate.calibrated, rate.length) == (banding.NULL_RATE, False, None)
    old = {k: v for k, v in load_calibration().items() if k != "false_positive_by_length"}
    assert null_rate_at(80.0, calibration=old) == NullRate(banding.NULL_RATE, None,
                                                          calibrated=False)

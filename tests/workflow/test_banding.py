"""The shear-banding test of a run and of a point (wetgran.analyse.banding): its
false-positive rate on linear profiles with known noise, its detection of plug flows,
the binomial rule over seeds, the stored object, and one real run whose stored object
agrees with its stored profiles."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from wetgran.analyse.banding import (
    AMPLITUDE_SCALE,
    BINOMIAL_RULE,
    FRAME_COUNT,
    FRAME_STRAIN,
    FRAME_VX,
    NO_PROFILES_RULE,
    NULL_RATE,
    OLD_RULE,
    OLD_STATISTIC,
    POINT_ALPHA,
    STATISTIC,
    WIDTH_SHARE,
    Banding,
    band_width,
    critical_count,
    point_banding,
    profile_test,
    rate_level,
)
from wetgran.storage import read_tree, write_tree

NBINS = 8
LY = 10.0
Y = (np.arange(NBINS) + 0.5) * LY / NBINS
RATE = 0.05
RATES = (0.05, 0.0302, 0.0182, 0.011, 0.00663, 0.004)
NOISE = 0.02


def _frames(rng: np.random.Generator, n_frames: int = 20, plug: str | None = None,
            rate: float = RATE, noise: float = NOISE) -> np.ndarray:
    """Per-frame profiles: the imposed line (or a plug flow) plus Gaussian noise."""
    line = rate * Y
    if plug == "middle":  # two blocks, the band in the middle of the box
        line = np.where(Y < LY / 2, 0.0, rate * LY)
    elif plug == "boundary":  # one block, the band across the periodic boundary
        line = np.full(NBINS, rate * LY / 2)
    return line + rng.normal(0.0, noise, (n_frames, NBINS))


def _counts(n_frames: int = 20) -> np.ndarray:
    return np.full((n_frames, NBINS), 12.0)


@pytest.mark.parametrize("alpha", [0.05, 0.2])
def test_linear_profiles_band_at_rate_alpha(alpha: float) -> None:
    rng = np.random.default_rng(7)
    draws = 600
    banded = sum(profile_test(Y, _frames(rng), _counts(), RATE, alpha=alpha).banded
                 for _ in range(draws))
    err = math.sqrt(alpha * (1 - alpha) / draws)
    assert abs(banded / draws - alpha) < 3 * err, banded / draws


@pytest.mark.parametrize("plug", ["middle", "boundary"])
def test_a_plug_flow_bands(plug: str) -> None:
    rng = np.random.default_rng(3)
    test = profile_test(Y, _frames(rng, plug=plug), _counts(), RATE)
    assert test.banded and test.p_value < 0.01
    assert test.reduced > 10 and test.dof == NBINS - 1 and test.n_blocks == 10


def test_a_small_persistent_deviation_is_below_the_floor() -> None:
    rng = np.random.default_rng(8)
    # a slow sine of 5 % of rate * L_y: significant, but within a homogeneous flow's
    # slow fluctuation for N = 100 (floor 0.15)
    vx = _frames(rng, noise=0.005) + 0.05 * RATE * LY * np.sin(2 * np.pi * Y / LY)
    small = profile_test(Y, vx, _counts(), RATE, n_atoms=100)
    assert small.p_value < 0.01 and small.amplitude == pytest.approx(0.05, abs=0.01)
    assert small.floor == pytest.approx(0.15) and not small.banded
    assert profile_test(Y, vx, _counts(), RATE).banded  # without N: no floor
    assert profile_test(Y, _frames(rng, plug="middle"), _counts(), RATE, n_atoms=100).banded


def test_the_transient_is_left_out() -> None:
    rng = np.random.default_rng(5)
    vx = np.vstack([_frames(rng, 10, plug="middle"), _frames(rng, 20)])
    strain = np.arange(30) * 0.05  # the first 10 frames before strain 0.5
    assert not profile_test(Y, vx, _counts(30), RATE, frame_strain=strain,
                            transient_strain=0.5).banded
    assert profile_test(Y, vx, _counts(30), RATE).banded


def test_too_few_frames_give_no_verdict() -> None:
    rng = np.random.default_rng(1)
    test = profile_test(Y, _frames(rng, 5, plug="middle"), _counts(5), RATE)
    assert not test.decided and not test.banded and math.isnan(test.p_value)


def test_an_alpha_outside_0_1_is_refused() -> None:
    with pytest.raises(ValueError, match=r"alpha = 1.5 is outside \(0, 1\)"):
        profile_test(Y, _frames(np.random.default_rng(1)), _counts(), RATE, alpha=1.5)


def _band(first: int, last: int) -> np.ndarray:
    """A profile sheared only between the bins ``first`` and ``last`` (a band)."""
    return RATE * LY * np.clip((Y - Y[first]) / (Y[last] - Y[first]), 0.0, 1.0)


@pytest.mark.parametrize(("vx", "expected"), [
    (RATE * Y + 0.3, 1.0),  # the whole gap shears; the drift does not count
    (np.where(Y < LY / 2, 0.0, RATE * LY), 1 / NBINS),  # one band in the middle
    (np.full(NBINS, 0.7), 1 / NBINS),  # one band across the periodic boundary
    (_band(3, 5), 2 * 0.8 / NBINS / 0.8),  # a band two bins thick: 1.6 of 2 intervals
    # a band against the shear: the periodic interval carries twice the jump
    (_band(3, 5)[::-1] - RATE * LY, 0.4 / NBINS / 0.8),
])
def test_band_width_of_known_profiles(vx: np.ndarray, expected: float) -> None:
    assert band_width(Y, vx, RATE) == pytest.approx(expected)


def test_band_width_of_noisy_frames() -> None:
    rng = np.random.default_rng(12)
    assert profile_test(Y, _frames(rng), _counts(), RATE).width > 0.95
    for plug in ("middle", "boundary"):
        assert profile_test(Y, _frames(rng, plug=plug), _counts(), RATE).width < 0.15
    # an empty bin is left out; a box with one occupied bin has no width
    counts = _counts()
    counts[:, 2] = 0
    assert profile_test(Y, _frames(rng), counts, RATE).width == pytest.approx(1.0, abs=0.05)
    assert math.isnan(band_width(Y[:1], np.zeros(1), RATE))


@pytest.mark.parametrize("share", [0.0, 1.5])
def test_band_width_refuses_a_share_outside_0_1(share: float) -> None:
    with pytest.raises(ValueError, match=rf"share = {share} is outside \(0, 1\]"):
        band_width(Y, RATE * Y, RATE, share=share)


@pytest.mark.parametrize(("n", "null_rate", "expected"),
                         [(12, 0.05, 4), (10, 0.05, 4), (2, 0.05, 2), (1, 0.05, None),
                          (0, 0.05, None), (12, 0.25, 8), (4, 0.25, 4), (3, 0.25, None)])
def test_critical_count_at_the_rule_level(n: int, null_rate: float,
                                          expected: int | None) -> None:
    assert critical_count(n, null_rate, POINT_ALPHA / len(RATES)) == expected


def _run(rng: np.random.Generator, plug_at: tuple[int, ...] = (),
         frames: bool = True) -> dict[str, Any]:
    """Stored data of one run: a profile group per rate (plug flows at ``plug_at``)."""
    profile = {}
    for k, rate in enumerate(RATES):
        vx = _frames(rng, 30, plug="middle" if k in plug_at else None, rate=rate,
                     noise=NOISE * rate / RATE)
        group: dict[str, Any] = {"rate": rate, "y": Y, "vx": vx.mean(axis=0),
                                 "max_deviation": 0.5 if k in plug_at else 0.05,
                                 "banded": k in plug_at}
        if frames:
            group.update({FRAME_VX: vx, FRAME_COUNT: _counts(30),
                          FRAME_STRAIN: np.arange(30) * 0.1})
        profile[f"{k:02d}"] = group
    return {"profile": profile}


@pytest.mark.parametrize(("n_banded", "bands"), [(4, True), (3, False)])
def test_a_point_bands_when_enough_seeds_band(n_banded: int, bands: bool) -> None:
    rng = np.random.default_rng(11)
    # seeds 1..12; the first n_banded band at the two slowest rates only
    stored = [_run(rng, plug_at=(4, 5) if i < n_banded else ()) for i in range(12)]
    b = point_banding(RATES, range(1, 13), stored, transient_strain=0.5, null_rate=0.05)
    assert b.rule == BINOMIAL_RULE and b.statistic == STATISTIC
    assert b.seeds_tested == (12,) * 6 and b.critical == (4,) * 6
    assert b.seeds_banded[4] >= n_banded and b.seeds_banded[5] >= n_banded
    assert b.banded is bands
    assert b.onset_rate == (RATES[4] if bands else None)
    # the sheared width: the whole gap where no seed bands, less where some do
    assert b.seed_width is not None and b.seed_width.shape == (12, 6)
    assert all(w > 0.95 for w in b.width[:4]) and b.width[4] < 1 - 0.8 * n_banded / 12
    assert b.seed_width[0, 4] < 0.15 and all(0 < e < 0.5 for e in b.width_err)


def test_too_few_seeds_leave_the_rate_undecided() -> None:
    rng = np.random.default_rng(6)
    b = point_banding(RATES, (1,), [_run(rng, plug_at=(2,))], transient_strain=0.5)
    assert b.seeds_banded[2] == 1 and b.critical == (None,) * 6
    assert not b.banded and b.undecided_rates == (RATES[2],)


def test_the_rule_keeps_a_homogeneous_point_below_point_alpha() -> None:
    rng = np.random.default_rng(2)
    alpha, points = 0.05, 4000
    critical = (critical_count(12, alpha, POINT_ALPHA / len(RATES)),) * len(RATES)
    banded = 0
    for _ in range(points):
        seed_banded = rng.random((12, len(RATES))) < alpha
        b = Banding(RATES, tuple(range(12)), np.zeros((12, 6)), np.zeros((12, 6)),
                    seed_banded, (12,) * 6, critical)
        banded += b.banded
    assert banded / points <= POINT_ALPHA


def test_a_file_without_frames_falls_back_to_the_old_rule() -> None:
    rng = np.random.default_rng(4)
    stored = [_run(rng, plug_at=(2,), frames=False)] + [_run(rng, frames=False)
                                                       for _ in range(3)]
    b = point_banding(RATES, (1, 2, 3, 4), stored, transient_strain=0.5)
    assert b.rule == OLD_RULE and b.statistic == OLD_STATISTIC and math.isnan(b.alpha)
    assert b.seeds_banded == (0, 0, 1, 0, 0, 0) and b.banded and b.onset_rate == RATES[2]
    assert b.to_json()["rule"].startswith("old:")
    # no per-frame profiles: no width, and an object stored without one reads back so
    assert b.seed_width is None and all(math.isnan(w) for w in b.width)
    assert "seed_width" not in b.to_json() and "seed_width" not in b.to_tree()
    assert Banding.from_json(b.to_json()).seed_width is None


def test_runs_without_profiles_test_nothing() -> None:
    b = point_banding(RATES, (1, 2), [{}, {}], transient_strain=0.5)
    assert b.rule == NO_PROFILES_RULE and not b.banded and b.onset_rate is None
    assert b.seeds_tested == (0,) * 6


def _banding() -> Banding:
    rng = np.random.default_rng(9)
    stored = [_run(rng, plug_at=(3, 4, 5)) for _ in range(4)] + [_run(rng)]
    return point_banding(RATES, (1, 2, 3, 4, 5), stored, transient_strain=0.5,
                         null_rate=0.05)


def test_the_stored_object_round_trips(tmp_path: Path) -> None:
    b = _banding()
    assert b.banded and b.onset_rate == RATES[3]
    with h5py.File(tmp_path / "b.h5", "w") as f:
        write_tree(f.create_group("banding"), b.to_tree())
    with h5py.File(tmp_path / "b.h5", "r") as f:
        back = Banding.from_tree(read_tree(f["banding"]))
    text = json.dumps(b.to_json())
    for other in (back, Banding.from_json(json.loads(text))):
        assert json.dumps(other.to_json()) == text
        assert np.array_equal(other.seed_p_value, b.seed_p_value, equal_nan=True)
    obj = b.to_json()
    assert obj["onset_rate"] == RATES[3] and obj["seeds"] == [1, 2, 3, 4, 5]
    assert obj["seeds_banded"][3:] == [4, 4, 4] and obj["critical_count"][3:] == [3, 3, 3]
    assert obj["alpha"] == 0.05 and obj["null_rate"] == 0.05
    assert obj["width_share"] == WIDTH_SHARE and len(obj["seed_width"]) == 5
    assert obj["width"][3] < 0.4 < 0.9 < obj["width"][0]
    assert np.array_equal(back.seed_width, b.seed_width)
    assert list(back.to_tree()["width"]) == obj["width"]


def test_a_real_run_stores_a_consistent_banding_object(
        tiny: dict[str, object], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from wetgran.orchestrate.measure import measure
    from wetgran.results.schema import Measurement, StatePoint
    from wetgran.storage import ResultsFile

    out = tmp_path / "real.h5"
    point = StatePoint(0.8, 0.01, 6.0)
    m = measure(point, out, seeds=(1, 2), **{**tiny, "dump_frames": 40})
    b = m.banding
    assert b is not None and b.rule == BINOMIAL_RULE and b.seeds == (1, 2)
    assert b.rates == tuple(m.rates) and b.seeds_tested == (2, 2, 2)
    # both seeds must band: NULL_RATE**2 <= POINT_ALPHA / 3 < NULL_RATE
    assert b.null_rate == NULL_RATE and b.critical == (2, 2, 2)
    assert ("shear_banding" in m.flags) is b.banded
    assert math.isnan(m.sigma_y) or not b.banded
    rf = ResultsFile(out)
    ladder = tiny["ladder"]
    for i, run_id in enumerate(m.run_ids):
        data = rf.read_run(run_id)["data"]
        for k, (key, prof) in enumerate(sorted(data["profile"].items())):
            vx, counts, strain = prof[FRAME_VX], prof[FRAME_COUNT], prof[FRAME_STRAIN]
            assert vx.shape == counts.shape and vx.shape[1] == 8
            assert np.all(counts.sum(axis=1) == data["n_atoms"])
            # the frames span the rung: from its start to its strain
            assert strain[0] >= 0 and strain[-1] == pytest.approx(
                ladder.strain_at(float(prof["rate"])), abs=strain[1] - strain[0] + 1e-9), key
            t = profile_test(prof["y"], vx, counts, float(prof["rate"]),
                             n_atoms=data["n_atoms"], frame_strain=strain,
                             transient_strain=ladder.transient_strain)
            assert t.decided and t.p_value == b.seed_p_value[i, k]
            assert t.amplitude == b.seed_amplitude[i, k] and t.floor == AMPLITUDE_SCALE / 6
            assert t.banded == b.seed_banded[i, k]
            assert t.width == b.seed_width[i, k] and 0 < t.width <= 1.05
    stored = Measurement.from_tree(m.key, rf.read_group(f"measurements/{m.key}"), out)
    assert stored.banding is not None
    assert json.dumps(stored.banding.to_json()) == json.dumps(b.to_json())
    assert Measurement.from_json(m.to_json()).banding.to_json() == b.to_json()
    # the box takes the null rate of its size: a calibration of L = 6 with a larger one
    # raises the count that makes the point band, through the real aggregation
    from wetgran.analyse import banding_calibration
    from wetgran.orchestrate.aggregate import aggregate
    from wetgran.params import RunParams

    cal = banding_calibration.load_calibration()
    table = [{**e, "null_rate": 0.6} if e["length"] == 6.0 else e
             for e in cal["false_positive_by_length"]]
    monkeypatch.setattr(banding_calibration, "load_calibration",
                        lambda: {**cal, "false_positive_by_length": table})
    runs = [RunParams.from_dict(rf.run_metadata()[r]["params"]) for r in m.run_ids]
    again = aggregate(point, runs, rf).banding
    assert again is not None and again.null_rate == 0.6 and again.critical == (None,) * 3
    assert not again.banded and again.seeds_banded == b.seeds_banded
    # where both seeds band (enough for the base null rate) the box's rate leaves the
    # rates undecided, and the measurement says so by a flag per rate
    from dataclasses import replace

    from wetgran.flags import banding_undecided
    from wetgran.orchestrate import aggregate as aggregate_module

    real = aggregate_module.point_banding
    monkeypatch.setattr(aggregate_module, "point_banding", lambda *a, **k: replace(
        real(*a, **k), seed_banded=np.ones((2, 3), dtype=bool)))
    m2 = aggregate(point, runs, rf)
    assert m2.banding is not None and m2.banding.unresolved_rates == tuple(m.rates)
    assert [f for f in m2.flags if f.startswith("banding_undecided")] == \
        [banding_undecided(r) for r in m.rates]
    assert "shear_banding" not in m2.flags


def test_a_null_rate_of_one_decides_no_count() -> None:
    rng = np.random.default_rng(11)
    stored = [_run(rng, plug_at=(4, 5)) for _ in range(12)]
    b = point_banding(RATES, range(1, 13), stored, transient_strain=0.5, null_rate=1.0)
    assert b.seeds_banded[4] == 12 and b.critical == (None,) * 6
    assert not b.banded and b.onset_rate is None and RATES[4] in b.undecided_rates


@pytest.mark.parametrize("null_rate", [0.0, 1.5, -0.1])
def test_a_null_rate_outside_0_1_is_refused(null_rate: float) -> None:
    with pytest.raises(ValueError, match=rf"null_rate = {null_rate} is outside \(0, 1\]"):
        point_banding(RATES, (1,), [{}], transient_strain=0.5, null_rate=null_rate)


def test_rates_that_the_box_leaves_undecided() -> None:
    rng = np.random.default_rng(11)
    stored = [_run(rng, plug_at=(4, 5) if i < 5 else ()) for i in range(12)]
    base = point_banding(RATES, range(1, 13), stored, transient_strain=0.5, null_rate=0.05)
    assert base.banded and base.unresolved_rates == ()
    wide = point_banding(RATES, range(1, 13), stored, transient_strain=0.5, null_rate=0.4)
    assert wide.critical == (10,) * 6 and not wide.banded
    assert wide.unresolved_rates == (RATES[4], RATES[5])
    # a count below the base one is not flagged: 3 of 12 at the base rate do not band
    few = [_run(rng, plug_at=(4,) if i < 3 else ()) for i in range(12)]
    assert point_banding(RATES, range(1, 13), few, transient_strain=0.5,
                         null_rate=0.4).unresolved_rates == ()
    from wetgran.flags import banding_undecided

    assert banding_undecided(0.004) == "banding_undecided@0.004"


@pytest.mark.parametrize(("n_rates", "level"), [(6, 0.05 / 6), (1, 0.05), (0, 0.05)])
def test_the_level_of_one_rate_is_the_union_bound(n_rates: int, level: float) -> None:
    assert rate_level(0.05, n_rates) == pytest.approx(level)

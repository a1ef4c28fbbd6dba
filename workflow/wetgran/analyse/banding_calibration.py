"""The measured false-positive and detection rates of the shear-banding detector.

``benchmarks/bench_banding.py`` runs the detector of :mod:`wetgran.analyse.banding` on
real runs: a homogeneous flow (phi = 0.80, eps = 0.01 at L = 6, 10 and 20), where every
seed that bands at a rate is a false positive, and two flows with clear bands
(phi = 0.45 and 0.50 at eps = 0.05, L = 10 and 20), where every one is a detection.
Its results (``benchmarks/results/bench_banding.json``) are summarised by
:func:`calibration_summary` into the package data ``wetgran/data/banding_calibration.json``
(:data:`CALIBRATION_FORMAT`, version :data:`CALIBRATION_VERSION`; the benchmark
rewrites it, and a test keeps the two in agreement).  :func:`load_calibration` reads
it back; :func:`detector_record` is the ``banding_detector`` object of the
phase-diagram export (:mod:`wetgran.phase_data`): the detector's settings and the
rates measured with them.

Rates are pooled over the box sizes: ``k`` banded seed-rates of ``n`` tested, with
one-sided 95 % Clopper-Pearson bounds (:func:`upper_bound`, :func:`lower_bound`): the
upper one of the false-positive rate (the number the null rate must exceed), the
lower one of the detection rate.

**The null rate by box size.**  The slow fluctuation of a homogeneous profile decays
more slowly than ``1 / sqrt(N)`` in large boxes (at L = 80, 6 of 24 seed-rates of the
dense points band, 4 of 4 at the slowest rate), so one null rate does not bound the
false positives at every size.  The summary therefore also holds, per calibrated box
length, the homogeneous cases' false positives (``false_positive_by_length``) and the
**null rate** of that length: the largest of

- :data:`wetgran.analyse.banding.NULL_RATE` (``alpha``, the rate the test is built for),
- the upper 95 % bound of the length's false-positive rate, pooled over its rates, and
- the largest fraction of seeds that band at any one rate of the length (false
  positives that gather at one rate are not bounded by the pooled rate).

:func:`null_rate_at` gives the null rate of a box: that of the smallest calibrated
length at or above it (false positives grow with the box, so the next larger length
bounds them), or of the largest calibrated length beyond it (``extrapolated``).  A
null rate of 1 means no count of banded seeds is improbable there: the point cannot
band at that size (its rates are undecided), and the data say which seeds band.
The rates were measured in 2D; a 3D box takes the base rate ``NULL_RATE``
(``calibrated`` False).
"""

from __future__ import annotations

import importlib.resources
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from scipy.stats import beta

from .banding import ALPHA, AMPLITUDE_SCALE, NULL_RATE, POINT_ALPHA, STATISTIC, WIDTH_SHARE

__all__ = [
    "BENCHMARK",
    "BENCHMARK_RESULTS",
    "CALIBRATION_FORMAT",
    "CALIBRATION_RESOURCE",
    "CALIBRATION_VERSION",
    "CONFIDENCE",
    "SETTINGS",
    "NullRate",
    "calibration_summary",
    "detector_record",
    "load_calibration",
    "lower_bound",
    "null_rate_at",
    "upper_bound",
]

CALIBRATION_FORMAT = "wetgran-banding-calibration"
"""``format`` of the calibration summary."""
CALIBRATION_VERSION = 2
"""``version`` of its layout (2: ``false_positive_by_length``)."""
CALIBRATION_RESOURCE = "banding_calibration.json"
"""Its name in the package data folder ``wetgran/data``."""
BENCHMARK = "benchmarks/bench_banding.py"
"""The benchmark that measures the rates."""
BENCHMARK_RESULTS = "benchmarks/results/bench_banding.json"
"""Where it writes them."""
CONFIDENCE = 0.95
"""Confidence of the one-sided bounds."""
SETTINGS = ("statistic", "alpha", "amplitude_scale", "null_rate", "point_alpha")
"""The detector's settings a calibration holds (those of the runs it measured)."""


def upper_bound(k: int, n: int, confidence: float = CONFIDENCE) -> float | None:
    """One-sided Clopper-Pearson upper bound of a rate of which ``k`` of ``n`` were seen."""
    if n <= 0:
        return None
    return 1.0 if k >= n else float(beta.ppf(confidence, k + 1, n - k))


def lower_bound(k: int, n: int, confidence: float = CONFIDENCE) -> float | None:
    """One-sided Clopper-Pearson lower bound of a rate of which ``k`` of ``n`` were seen."""
    if n <= 0:
        return None
    return 0.0 if k <= 0 else float(beta.ppf(1.0 - confidence, k, n - k + 1))


def _length(name: str) -> float:
    """The box length of an entry ``"L10"`` of the benchmark's ``lengths``."""
    return float(name.lstrip("L"))


def _rate(bench: Mapping[str, Any], kind: str) -> dict[str, Any]:
    """The seed-rates of the cases of ``kind``, pooled over the lengths, with each case."""
    cases = []
    for name, entry in sorted(bench["lengths"].items(), key=lambda item: _length(item[0])):
        for case, c in entry["cases"].items():
            if c["kind"] == kind:
                cases.append({"case": case, "length": _length(name),
                              "seed_rate_banded": int(c["seed_rate_banded"]),
                              "seed_rate_tests": int(c["seed_rate_tests"]),
                              "point_bands": bool(c["point_bands"]),
                              "onset_rate": c["onset_rate"], "command": c["command"]})
    k = sum(c["seed_rate_banded"] for c in cases)
    n = sum(c["seed_rate_tests"] for c in cases)
    return {"k": k, "n": n, "fraction": k / n if n else None,
            "lower_95": lower_bound(k, n), "upper_95": upper_bound(k, n),
            "points_banded": sum(c["point_bands"] for c in cases), "points": len(cases),
            "lengths": sorted({c["length"] for c in cases}), "cases": cases}


def _by_length(bench: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per box length, the homogeneous cases' false positives and the length's null rate
    (module docstring), smallest length first."""
    out = []
    for name, entry in sorted(bench["lengths"].items(), key=lambda item: _length(item[0])):
        homog = [(case, c) for case, c in entry["cases"].items() if c["kind"] == "homogeneous"]
        if not homog:
            continue
        k = sum(int(c["seed_rate_banded"]) for _, c in homog)
        n = sum(int(c["seed_rate_tests"]) for _, c in homog)
        per_rate: dict[float, list[int]] = {}
        for _, c in homog:
            for row in c["per_rate"]:
                counts = per_rate.setdefault(round(float(row["rate"]), 12), [0, 0])
                counts[0] += int(row["seeds_banded"])
                counts[1] += int(row["seeds"])
        rates = [{"rate": r, "seeds_banded": kb, "seeds": nb}
                 for r, (kb, nb) in sorted(per_rate.items(), reverse=True)]
        worst = max((r["seeds_banded"] / r["seeds"] for r in rates if r["seeds"]), default=0.0)
        upper = upper_bound(k, n)
        out.append({"length": _length(name), "k": k, "n": n,
                    "fraction": k / n if n else None, "upper_95": upper,
                    "largest_rate_fraction": worst, "per_rate": rates,
                    "null_rate": max(NULL_RATE, upper if upper is not None else 1.0, worst),
                    "cases": [case for case, _ in homog]})
    return out


def calibration_summary(bench: Mapping[str, Any]) -> dict[str, Any]:
    """The package-data summary of the benchmark's results ``bench`` (module docstring).

    Raises
    ------
    ValueError
        If ``bench`` has no ``lengths``, or its lengths were measured with different
        detector settings (rerun the benchmark at every length).
    """
    lengths = bench.get("lengths") if isinstance(bench, Mapping) else None
    if not lengths:
        raise ValueError(f"the banding benchmark results hold no 'lengths': run "
                         f"'python {BENCHMARK}' to write {BENCHMARK_RESULTS}")
    settings = {name: {s: entry[s] for s in SETTINGS} for name, entry in lengths.items()}
    first = next(iter(settings.values()))
    differing = [name for name, s in settings.items() if s != first]
    if differing:
        raise ValueError(f"the banding benchmark's lengths {', '.join(sorted(differing))} were "
                         f"measured with settings {settings[differing[0]]}, not {first}: rerun "
                         f"'python {BENCHMARK} --length L' at every length")
    ordered = sorted(lengths.items(), key=lambda item: _length(item[0]))
    return {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION,
            "benchmark": BENCHMARK, "source": BENCHMARK_RESULTS,
            "commands": [entry["command"] for _, entry in ordered],
            "confidence": CONFIDENCE, **first,
            "false_positive_rate": _rate(bench, "homogeneous"),
            "false_positive_by_length": _by_length(bench),
            "detection_rate": _rate(bench, "banded")}


def load_calibration() -> dict[str, Any]:
    """The calibration summary shipped in the package (``wetgran/data``).

    Raises
    ------
    ValueError
        If it is of another format or a newer version than this wetgran reads.
    """
    resource = importlib.resources.files("wetgran") / "data" / CALIBRATION_RESOURCE
    doc = json.loads(resource.read_text(encoding="utf-8"))
    if doc.get("format") != CALIBRATION_FORMAT or doc.get("version", math.inf) > \
            CALIBRATION_VERSION:
        raise ValueError(f"wetgran/data/{CALIBRATION_RESOURCE} has format "
                         f"{doc.get('format')!r} version {doc.get('version')!r}; this wetgran "
                         f"reads {CALIBRATION_FORMAT!r} up to version {CALIBRATION_VERSION}: "
                         "reinstall wetgran")
    return doc


@dataclass(frozen=True)
class NullRate:
    """The null rate of a box (:func:`null_rate_at`).

    Attributes
    ----------
    value : float
        Probability that a seed of a homogeneous flow bands at a rate, in ``(0, 1]``.
    length : float or None
        The calibrated box length it comes from (None when not calibrated).
    calibrated : bool
        Whether the calibration covers this box (False in 3D).
    extrapolated : bool
        Whether the box is larger than every calibrated length.
    """

    value: float
    length: float | None
    calibrated: bool = True
    extrapolated: bool = False


def null_rate_at(length: float, dimension: int = 2,
                 calibration: Mapping[str, Any] | None = None) -> NullRate:
    """The null rate of a box of side ``length`` (module docstring).

    Parameters
    ----------
    length
        Box length in mean diameters.
    dimension
        2 or 3; the calibration is 2D, a 3D box gets the base rate ``NULL_RATE``.
    calibration
        The summary (default the package's, :func:`load_calibration`).
    """
    if dimension != 2:
        return NullRate(NULL_RATE, None, calibrated=False)
    cal = load_calibration() if calibration is None else calibration
    table = sorted(cal.get("false_positive_by_length") or (), key=lambda e: e["length"])
    if not table:
        return NullRate(NULL_RATE, None, calibrated=False)
    for entry in table:
        if float(length) <= float(entry["length"]) * (1.0 + 1e-9):
            return NullRate(float(entry["null_rate"]), float(entry["length"]))
    last = table[-1]
    return NullRate(float(last["null_rate"]), float(last["length"]), extrapolated=True)


def detector_record(calibration: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``banding_detector`` object of the phase-diagram export.

    The settings of :mod:`wetgran.analyse.banding` (``statistic``, ``alpha``,
    ``amplitude_scale``, ``null_rate``, ``point_alpha``, ``width_share``) and the
    ``false_positive_rate``, ``false_positive_by_length`` (with each length's null
    rate) and ``detection_rate`` of ``calibration`` (default the package's,
    :func:`load_calibration`), each with how it was measured (``k`` of ``n``
    seed-rates, the bounds, the box lengths, the cases and their commands);
    ``calibration`` names the summary and ``calibration_applies`` says whether it was
    measured with the settings given here.
    """
    cal = load_calibration() if calibration is None else calibration
    settings = {"statistic": STATISTIC, "alpha": ALPHA, "amplitude_scale": AMPLITUDE_SCALE,
                "null_rate": NULL_RATE, "point_alpha": POINT_ALPHA}
    return {**settings, "width_share": WIDTH_SHARE,
            "calibration": {"resource": f"wetgran/data/{CALIBRATION_RESOURCE}",
                            "format": cal["format"], "version": cal["version"],
                            "benchmark": cal["benchmark"], "source": cal["source"],
                            "commands": list(cal["commands"]),
                            "confidence": cal["confidence"]},
            "calibration_applies": all(cal.get(k) == v for k, v in settings.items()),
            "false_positive_rate": dict(cal["false_positive_rate"]),
            "false_positive_by_length": [dict(e) for e in
                                         cal.get("false_positive_by_length") or ()],
            "detection_rate": dict(cal["detection_rate"])}

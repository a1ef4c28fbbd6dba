"""Stored runs of one state point -> its :class:`~wetgran.results.schema.Measurement`.

:func:`aggregate` averages the runs of a point over seeds, fits the offsets at
vanishing shear rate (:mod:`wetgran.reduce.offsets`) with their bootstrap over seeds,
turns them into the principal stresses (Eq. 1) and the von Mises yield stress (Eq. 2,
:mod:`wetgran.reduce.stress`), combines the energy balance of every rate
(:mod:`wetgran.analyse.balance`) and sets the flags: no yield stress without a plateau,
with shear banding (:func:`wetgran.analyse.banding.point_banding`, stored as the
measurement's ``banding``) or with a run stopped by a run guard.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..analyse.balance import (
    ENERGY_ACCOUNTING,
    NO_SERIES,
    EnergyBalance,
    combine_seeds,
    energy_balance,
)
from ..analyse.banding import point_banding
from ..analyse.banding_calibration import null_rate_at
from ..analyse.ladder import (
    ACCOUNTING_KEY,
    BALANCE_KEYS,
    CONTACT_KEYS,
    DRIFT_LIMIT,
    balance_tree,
)
from ..constants import PHI_SHEAR_BANDS
from ..flags import (
    ABOVE_ONSET,
    BOOTSTRAP_FAILED,
    LOW_PHI,
    NO_PLATEAU,
    SHEAR_BANDING,
    TURNOVER,
    banding_undecided,
    energy_imbalance,
    not_stationary,
    of_component,
)
from ..params import RunParams
from ..reduce.offsets import OffsetFit, bootstrap_offsets, fit_offset
from ..reduce.stress import (
    COMPONENTS,
    TURNOVER_COMPONENT,
    YieldStress,
    components,
    seed_average,
    turnover,
    yield_stress,
    yield_stress_3d,
)
from ..results.schema import (
    CURVES,
    AboveOnset,
    ComponentFit,
    Measurement,
    StatePoint,
    measurement_key,
)
from ..simulate.series import Violation
from ..storage import ResultsFile

__all__ = ["MIN_RATES_ABOVE_ONSET", "above_onset", "aggregate", "component_offsets",
           "current_balance", "dissipation_powers", "run_balance", "series_balances"]

MIN_RATES_ABOVE_ONSET = 3
"""Fewest rates above the banding onset for :func:`above_onset` to fit offsets."""


def run_balance(data: dict[str, Any], params: RunParams) -> tuple[np.ndarray, np.ndarray,
                                                                   tuple[str, ...]]:
    """Per-rate energy ratios and errors of a stored run, and the missing terms.

    Read from the run's summary; a run stored before the energy balance existed
    gets it from its stored series over the same windows, with the terms those
    series allow (see :func:`wetgran.analyse.balance.energy_balance`); a run without
    stored series gets NaN.
    """
    summary = data["summary"]
    if BALANCE_KEYS["ratio"] in summary:
        missing = str(summary.get("energy_missing", ""))
        return (np.asarray(summary[BALANCE_KEYS["ratio"]], dtype=float),
                np.asarray(summary[BALANCE_KEYS["error"]], dtype=float),
                tuple(m for m in missing.split(",") if m))
    if "series" not in data:  # nothing to compute it from
        nan = np.full(len(params.ladder.rates), np.nan)
        return nan, nan.copy(), (NO_SERIES,)
    balances = series_balances(data, params)
    return (np.array([b.ratio for b in balances]), np.array([b.error for b in balances]),
            tuple(sorted({m for b in balances for m in b.missing})))


def series_balances(data: Mapping[str, Any], params: RunParams) -> list[EnergyBalance]:
    """The energy balance of every rate of a stored run, computed from its stored series
    over the windows of its summary (``start_index`` of each rate's series)."""
    out = []
    for key in sorted(data["series"]):
        group = data["series"][key]
        sample_dt = params.ladder.sample_interval(params.integration.dt_at(float(group["rate"])))
        start = int(group["start_index"])
        window = {k: v[start:] for k, v in group.items() if isinstance(v, np.ndarray)}
        out.append(energy_balance(window, rate=float(group["rate"]),
                                  area=params.system.length**params.model.dimension,
                                  sample_dt=sample_dt, eps=params.model.eps))
    return out


def current_balance(data: dict[str, Any], params: RunParams) -> dict[str, Any]:
    """A stored run whose summary holds its energy balance in the current accounting.

    A run with granular contacts whose summary is of an older accounting
    (:data:`~wetgran.analyse.ladder.ACCOUNTING_KEY` below
    :data:`~wetgran.analyse.balance.ENERGY_ACCOUNTING`) is balanced again from its stored
    series (:func:`series_balances`), and the balance entries of its summary are
    replaced; every other run is returned as it is.  Nothing is written to the file.
    """
    summary = data.get("summary", {})
    stale = (CONTACT_KEYS["friction"] in summary and "series" in data
             and int(summary.get(ACCOUNTING_KEY, 1)) < ENERGY_ACCOUNTING)
    if not stale:
        return data
    return {**data, "summary": {**summary, **balance_tree(series_balances(data, params))}}


def dissipation_powers(summaries: Sequence[Mapping[str, Any]]) -> dict[str, list[float]]:
    """Seed means of the shear power and of the rupture, friction and damping
    dissipation rates per rate (energy over the balance window's duration, whole box),
    for runs with granular contacts; empty for others (their summaries hold no
    ``energy_friction``)."""
    if not summaries or not all(CONTACT_KEYS["friction"] in s for s in summaries):
        return {}
    terms = {"shear": BALANCE_KEYS["work"], "rupture": BALANCE_KEYS["dissipated"],
             "friction": CONTACT_KEYS["friction"], "damping": CONTACT_KEYS["damping"]}
    out = {}
    for name, key in terms.items():
        rates = [np.asarray(s[key], dtype=float) / np.asarray(s[BALANCE_KEYS["duration"]],
                                                              dtype=float)
                 for s in summaries]
        out[name] = [float(v) for v in np.mean(rates, axis=0)]
    return out


def aggregate(point: StatePoint, runs: Sequence[RunParams], results: ResultsFile, *,
              n_boot: int = 200, rng_seed: int = 12345) -> Measurement:
    """Seed averages, offsets and the yield stress of the stored runs of one point.

    Runs stopped by a run guard are left out of every average; if there is
    one, the measurement has no yield stress (NaN offsets and ``sigma_y``), a
    flag ``unstable: <reason> at step <N>`` per failed run and their details in
    ``extra["failed_runs"]``.
    """
    stored = [current_balance(results.read_run(p.run_id)["data"], p) for p in runs]
    failed = [{"seed": p.system.seed, "run_id": p.run_id, **s["failure"]}
              for p, s in zip(runs, stored, strict=True) if s.get("status") == "failed"]
    key = _key(point, runs[0])
    if not failed:
        return replace(_aggregate_stable(point, runs, stored, n_boot=n_boot,
                                         rng_seed=rng_seed), key=key)
    stable = [(p, s) for p, s in zip(runs, stored, strict=True) if s.get("status") != "failed"]
    if stable:
        m = _aggregate_stable(point, [p for p, _ in stable], [s for _, s in stable],
                              n_boot=n_boot, rng_seed=rng_seed)
    else:
        m = _unmeasured(point, runs[0], stored[0])
    flags = list(dict.fromkeys(Violation.from_dict(f).flag for f in failed))
    nan = float("nan")
    return replace(
        m, run_ids=tuple(p.run_id for p in runs), seeds=tuple(p.system.seed for p in runs),
        fits={c: replace(f, offset=nan, offset_err=nan) for c, f in m.fits.items()},
        offsets={c: (nan, nan) for c in COMPONENTS},
        yield_stress=YieldStress(nan, nan, nan, nan, nan, nan),
        above_onset=(None if m.above_onset is None else
                     replace(m.above_onset, yield_stress=YieldStress(*(nan,) * 6))),
        flags=(*flags, *(f for f in m.flags if f != ABOVE_ONSET)),
        extra={**m.extra, "failed_runs": failed}, key=key)


def _key(point: StatePoint, run: RunParams) -> str:
    """The measurement's name: the point's, qualified by the scene of its runs."""
    m = run.model
    return measurement_key(point.phi, point.eps, point.length, dimension=m.dimension,
                           friction=m.friction, restitution=m.restitution)


def _unmeasured(point: StatePoint, run: RunParams, data: dict[str, Any]) -> Measurement:
    """A measurement of which every run failed: NaN curves, no fits."""
    rates = np.asarray(run.ladder.rates, dtype=float)
    nan = np.full(rates.size, np.nan)
    return Measurement(point=point, run_ids=(), seeds=(), rates=rates,
                       curves={name: (nan, nan) for name in CURVES}, fits={}, offsets={},
                       yield_stress=YieldStress(*(float("nan"),) * 6), flags=(),
                       extra={"phi_realised": float(data["phi_realised"]),
                              "n_atoms": int(data["n_atoms"])})


def _aggregate_stable(point: StatePoint, runs: Sequence[RunParams],
                      stored: Sequence[dict[str, Any]], *, n_boot: int,
                      rng_seed: int) -> Measurement:
    """:func:`aggregate` of runs that all finished."""
    rates = np.asarray(stored[0]["summary"]["rate"], dtype=float)
    comps = components(runs[0].model.dimension)
    names = (*CURVES, *(c for c in comps if c not in CURVES))
    per_seed = {name: np.array([s["summary"][name] for s in stored]) for name in names}
    per_seed_err = {name: np.array([s["summary"][f"{name}_err"] for s in stored])
                    for name in names}
    curves = {}
    for name in names:
        mean, err = seed_average(per_seed[name], per_seed_err[name], floor=True)
        curves[name] = (np.atleast_1d(mean), np.atleast_1d(err))

    fits, offsets, flags = component_offsets(rates, curves, per_seed, per_seed_err,
                                             n_boot=n_boot, rng_seed=rng_seed, names=comps)
    ys, principal_3d = _yield(offsets, comps)
    no_plateau = [c for c in comps if NO_PLATEAU in fits[c].flags]
    banding = point_banding(rates, [p.system.seed for p in runs], stored,
                            runs[0].ladder.transient_strain,
                            null_rate=null_rate_at(runs[0].system.length,
                                                   runs[0].model.dimension).value)
    banded = banding.banded
    above = (above_onset(rates, banding.onset_rate, curves, per_seed, per_seed_err,
                         n_boot=n_boot, rng_seed=rng_seed, names=comps) if banded else None)
    # a weakening S_xy explains the missing plateau of a point that does not band
    if (not banded and NO_PLATEAU in fits[TURNOVER_COMPONENT].flags
            and turnover(rates, *curves[TURNOVER_COMPONENT])):
        flags.append(of_component(TURNOVER_COMPONENT, TURNOVER))
    extra_ys: dict[str, Any] = {}
    if no_plateau or banded:
        # without a plateau there is no offset to extrapolate to; a flow that
        # splits into shear bands has no single yield stress (it depends on
        # history, paper Fig. 3): report none, keep the extrapolation in extra
        extra_ys = {"extrapolated_sigma_y": ys.sigma_y,
                    "extrapolated_offsets": {c: offsets[c][0] for c in comps}}
        nan = float("nan")
        for c in no_plateau:
            offsets[c] = (nan, nan)
        ys = YieldStress(nan, nan, nan, nan, nan, nan)
        principal_3d = {k: nan for k in principal_3d}

    if runs[0].model.dimension == 2 and point.phi < PHI_SHEAR_BANDS:  # the paper's disks
        flags.append(LOW_PHI)
    for s in stored:
        drift = np.asarray(s["summary"].get("drift", np.zeros(rates.size)))
        for k in np.flatnonzero(drift > DRIFT_LIMIT):
            flag = not_stationary(rates[k])
            if flag not in flags:
                flags.append(flag)
    balances = [run_balance(s, p) for s, p in zip(stored, runs, strict=True)]
    energy = combine_seeds(rates, [b[0] for b in balances], [b[1] for b in balances],
                           [b[2] for b in balances])
    flags += [energy_imbalance(b.rate) for b in energy if b.flagged]
    flags += [banding_undecided(r) for r in banding.unresolved_rates]
    if banded:
        flags.append(SHEAR_BANDING)
        if above is not None and math.isfinite(above.yield_stress.sigma_y):
            flags.append(ABOVE_ONSET)
    extra: dict[str, Any] = {
        **extra_ys,
        **principal_3d,
        "phi_realised": float(stored[0]["phi_realised"]),
        "n_atoms": int(stored[0]["n_atoms"]),
        "T_G": [float(v) for v in curves["T_G"][0]],
        "bridges_per_particle": [float(v) / 2 for v in curves["z_bridge"][0]],
        "rupture_rate": [float(np.mean([s["summary"]["rupture_rate"][k] for s in stored]))
                         for k in range(rates.size)],
    }
    powers = dissipation_powers([s["summary"] for s in stored if s.get("status") != "failed"])
    if powers:
        extra["dissipation_power"] = powers
    return Measurement(point=point, run_ids=tuple(p.run_id for p in runs),
                       seeds=tuple(p.system.seed for p in runs), rates=rates, curves=curves,
                       fits={c: ComponentFit.of_fit(c, f, offsets[c]) for c, f in fits.items()},
                       offsets=offsets, yield_stress=ys, flags=tuple(flags),
                       energy_balance=energy, extra=extra, banding=banding,
                       above_onset=above)


def _yield(offsets: Mapping[str, tuple[float, float]], comps: tuple[str, ...]
           ) -> tuple[YieldStress, dict[str, float]]:
    """The yield stress of the offsets of ``comps`` (Eq. 2 for disks, the von Mises stress
    of three dimensions for spheres) and, for spheres, the smallest principal stress
    ``sigma3`` with its error (an ``extra`` of the measurement)."""
    if comps == COMPONENTS:
        return yield_stress(offsets), {}
    ys3 = yield_stress_3d(offsets)
    return ys3.yield_stress, {"sigma3": ys3.sigma3, "sigma3_err": ys3.sigma3_err}


def component_offsets(rates: np.ndarray, curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
                      per_seed: Mapping[str, np.ndarray], per_seed_err: Mapping[str, np.ndarray],
                      *, n_boot: int, rng_seed: int, names: tuple[str, ...] = COMPONENTS
                      ) -> tuple[dict[str, OffsetFit], dict[str, tuple[float, float]], list[str]]:
    """Offset fit, offset with its bootstrap error over seeds, and flags per component.

    Parameters
    ----------
    rates
        The rates of the curves.
    curves
        ``name -> (seed mean, error)`` at those rates (:data:`COMPONENTS` at least).
    per_seed, per_seed_err
        ``name -> (seeds, rates)`` values and block errors of each seed.
    n_boot, rng_seed
        Bootstrap replicas and the seed of their generator (one generator for the
        components in the order of :data:`COMPONENTS`).
    names
        The components (:data:`~wetgran.reduce.stress.COMPONENTS_3D` for spheres).

    Returns
    -------
    fits, offsets, flags
        The fit per component, ``(offset, error)`` per component (the error never
        below the fit's own), and the fit flags as measurement flags.
    """
    flags: list[str] = []
    fits, offsets = {}, {}
    rng = np.random.default_rng(rng_seed)
    for comp in names:
        mean, err = curves[comp]
        fit = fit_offset(rates, mean, err)
        fits[comp] = fit
        flags += [of_component(comp, f) for f in fit.flags]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                value, boot_err = bootstrap_offsets(
                    rates, per_seed[comp], per_seed_err[comp], n_boot=n_boot, rng=rng,
                    models=[fit.model])
        except RuntimeError:  # most replicas could not be fitted
            value, boot_err = fit.offset, float("nan")
            flags.append(of_component(comp, BOOTSTRAP_FAILED))
        # the bootstrap over a few seeds is coarse: never report less than the
        # fit's own error of the offset
        err = max(boot_err, fit.offset_err) if math.isfinite(boot_err) else fit.offset_err
        offsets[comp] = (float(value), float(err))
    return fits, offsets, flags


def above_onset(rates: np.ndarray, onset_rate: float | None,
                curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
                per_seed: Mapping[str, np.ndarray], per_seed_err: Mapping[str, np.ndarray],
                *, n_boot: int, rng_seed: int, names: tuple[str, ...] = COMPONENTS
                ) -> AboveOnset:
    """The offsets and yield stress of a banded point fitted on the rates above its onset.

    The rates strictly faster than ``onset_rate`` are fitted as a whole ladder is
    (:func:`component_offsets`: the same models, bootstrap over seeds and error
    floor); with fewer than :data:`MIN_RATES_ABOVE_ONSET` of them, or a component
    without a plateau there, the yield stress is NaN.
    """
    nan = float("nan")
    keep = (np.asarray(rates, dtype=float) > onset_rate if onset_rate is not None
            else np.zeros(len(rates), dtype=bool))
    used = np.asarray(rates, dtype=float)[keep]
    if used.size < MIN_RATES_ABOVE_ONSET:
        return AboveOnset(onset_rate, tuple(float(r) for r in used), {}, {},
                          YieldStress(*(nan,) * 6), ())
    fits, offsets, flags = component_offsets(
        used, {c: (curves[c][0][keep], curves[c][1][keep]) for c in names},
        {c: per_seed[c][:, keep] for c in names},
        {c: per_seed_err[c][:, keep] for c in names}, n_boot=n_boot, rng_seed=rng_seed,
        names=names)
    ys = _yield(offsets, names)[0]
    if any(NO_PLATEAU in f.flags for f in fits.values()):
        ys = YieldStress(*(nan,) * 6)
    return AboveOnset(onset_rate, tuple(float(r) for r in used),
                      offsets, {c: fits[c].model for c in names}, ys, tuple(flags))

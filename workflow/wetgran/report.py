"""Figures and a markdown report of a wetgran results file (paper, Figs. 2--5).

:func:`make_report` reads the measurements (and, if present, the phase-diagram fit)
of a results file written by :class:`wetgran.storage.ResultsFile` and writes into an
output directory

``fig1_<key>.png``
    per measurement: the principal stresses (Eq. 1) of the seed-averaged components,
    rate by rate with error bars, as the rate falls toward the offsets, and the von
    Mises ellipse of the measured ``sigma_y`` (Eq. 2): the paper's Fig. 1 with data;
``fig2_<key>.png``
    per measurement: the stress components minus their offsets against the shear rate
    (paper, Fig. 2; ``Sxy`` red squares, ``Sxx`` black circles, ``Syy`` blue diamonds)
    with the fitted offset models, and the granular temperature ``T_G`` (log--log);
``fig_ladder_<key>.png``
    per measurement: the raw components with the fitted models, continued (dashed)
    below the slowest rate, and the offsets ``S0 +- err`` as horizontal lines -- how
    the extrapolation to ``rate -> 0`` was done;
``fig_energy_<key>.png``
    per measurement with a stored energy balance: shear work over rupture dissipation
    plus the change of kinetic and potential energy against the rate, per seed and
    combined (:mod:`wetgran.analyse.balance`);
``fig3_sigma_phi.png``
    if at least two measurements share ``eps`` at different ``phi``: ``sigma_y(phi)``
    per ``eps`` with the Eq. 6 fit, and ``sigma_y / eq6_scaling(phi)``;
``fig4_sigma_eps.png``
    if at least two measurements share ``phi`` at different ``eps``: ``sigma_y(eps)``
    per ``phi`` (log--log) with the ``eps**(1/2)`` line, and ``sigma_y / eps**(1/2)``;
``fig5_collapse.png``
    if there are at least two measurements: ``sigma_y / (eps**(1/2) eq6_scaling(phi))``
    with ``B`` (``/phase_diagram``, else :func:`wetgran.reduce.scaling.fit_eq7`) and the
    paper's ``B = 9.1 +- 1.1``;
``fig_phase_diagram.png``
    if the measurements span at least two ``phi`` and two ``eps > 0``: the jamming
    phase diagram in the ``(phi, eps)`` plane, ``sigma_y`` as colour (log scale) and
    contours interpolated on the measured grid, the measured points marked and the
    points without a number or with flags drawn distinctly (:func:`plot_phase_map`);
``report.md``
    the table of all measurements, the comparison with Eq. 7 for ``B = 9.1``, the
    energy balance, the phase-diagram fit, the software versions of the runs and
    links to the figures.

The source is a results file (HDF5) or a phase-diagram document written by
``wetgran export`` (``.json``, :mod:`wetgran.phase_data`): both give the same figures.

Units are those of the simulations: stresses in ``F_c/D``, rates in ``1/tau``, the
granular temperature (``compute temp/deform``, ``k_B = 1``) in ``F_c D``.

The figures are drawn with :class:`matplotlib.figure.Figure` and saved through the
Agg canvas, without ``pyplot``: no global state is touched and no display is needed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter
from matplotlib.tri import LinearTriInterpolator, Triangulation
from numpy.typing import ArrayLike

from .analyse.balance import BALANCE_SIGMAS, BALANCE_TOLERANCE
from .constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from .flags import SHEAR_BANDING
from .phase_data import load_phase_json, scaling_fits
from .records import (
    MODEL_ALIASES,
    PHASE_DIAGRAM,
    ComponentFit,
    FloatArray,
    Measurement,
    PhaseDiagram,
    RunInfo,
    eq6_or_nan,
    eq7_basis,
    load_measurements,
    read_results,
)
from .reduce.scaling import ScalingFit, eq6_scaling, fit_eps_exponent, fit_eq6, fit_eq7
from .reduce.stress import COMPONENTS, YieldStress, yield_stress
from .storage import ResultsFile

__all__ = [
    "DPI",
    "MODEL_ALIASES",
    "PAPER_B",
    "PAPER_B_ERR",
    "PHASE_DIAGRAM",
    "ComponentFit",
    "Measurement",
    "PhaseDiagram",
    "Prefactor",
    "ReportResult",
    "RunInfo",
    "eq7_prediction",
    "format_pm",
    "load_measurements",
    "make_report",
    "plot_energy_balance",
    "plot_fig1",
    "plot_phase_map",
    "principal_path",
]

DPI: int = 150
"""Resolution of the PNG figures."""
EXTRAPOLATION: float = 10**1.5
"""Fitted curves are continued (dashed) down to ``rate_min / EXTRAPOLATION``."""

RATE_LABEL = r"shear rate $\dot\gamma$ [$\tau^{-1}$]"
STRESS_UNIT = r"[$F_c/D$]"
TG_LABEL = r"granular temperature $T_G$ [$F_c\,D$]"
SYMBOL = {"Sxx": r"$S_{xx}$", "Syy": r"$S_{yy}$", "Sxy": r"$S_{xy}$"}
STYLE = {"Sxx": ("o", "black"), "Syy": ("D", "tab:blue"), "Sxy": ("s", "tab:red")}
"""Marker and colour per component, as in the paper's Fig. 2."""
GROUP_MARKERS = ("o", "s", "D", "^", "v", "<", ">", "p")
GROUP_COLORS = ("black", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange",
                "tab:brown", "tab:cyan")
"""Marker and colour cycle of the series in Figs. 3--5 (black, red, blue as in the paper)."""


# --------------------------------------------------------------------------------------
# formatting
# --------------------------------------------------------------------------------------


def format_pm(value: float, error: float, digits: int = 2) -> str:
    """Format ``value +- error`` with ``digits`` significant digits of the error.

    The value is rounded to the decimal place of the error's last shown digit, e.g.
    ``format_pm(9.1234, 1.1) == "9.1 ± 1.1"`` and ``format_pm(4.4803, 0.03) ==
    "4.480 ± 0.030"``.  Magnitudes below ``1e-3`` or from ``1e5`` on use a common power
    of ten, ``"(1.23 ± 0.12)e-05"``.

    Parameters
    ----------
    value, error : float
        The number and its standard error.
    digits : int, optional
        Significant digits of the error (default 2).

    Returns
    -------
    str
        ``"n/a"`` for a non-finite value; the value alone (4 significant digits) for a
        non-finite or negative error; ``"<value> ± 0"`` for a zero error.
    """
    if not math.isfinite(value):
        return "n/a"
    if not math.isfinite(error) or error < 0:
        return f"{value:.4g}"
    if error == 0:
        return f"{value:.4g} ± 0"
    error_exponent = math.floor(math.log10(error))
    exponent = math.floor(math.log10(max(abs(value), error)))
    if exponent < -3 or exponent >= 5:
        decimals = max(0, digits - 1 - (error_exponent - exponent))
        scale = 10.0**exponent
        return f"({value / scale:.{decimals}f} ± {error / scale:.{decimals}f})e{exponent:+03d}"
    decimals = max(0, digits - 1 - error_exponent)
    return f"{value:.{decimals}f} ± {error:.{decimals}f}"


def _num(value: float, spec: str = ".4g") -> str:
    return format(value, spec) if math.isfinite(value) else "n/a"


def _cell(text: str) -> str:
    """Escape a markdown table cell."""
    return text.replace("|", r"\|").replace("\n", " ")


def _set_label(symbol: str, values: Iterable[float]) -> str:
    """``"L = 20"`` for one distinct value, ``"L ∈ {20, 40}"`` for several."""
    distinct = sorted({float(v) for v in values})
    if len(distinct) == 1:
        return f"{symbol} = {distinct[0]:g}"
    return f"{symbol} ∈ {{{', '.join(f'{v:g}' for v in distinct)}}}"


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", key).strip("_") or "measurement"


# --------------------------------------------------------------------------------------
# scaling analysis (Eqs. 6 and 7)
# --------------------------------------------------------------------------------------


def eq7_prediction(phi: float, eps: float, B: float = PAPER_B,
                   B_err: float = PAPER_B_ERR) -> tuple[float, float]:
    """Yield stress predicted by Eq. 7, ``B eps**(1/2) (phi/(0.84 - phi))**(2/3) phi**2``.

    Parameters
    ----------
    phi, eps : float
        Packing fraction and capillary bridge energy.
    B, B_err : float, optional
        Prefactor and its error (default the paper's ``9.1 +- 1.1``).

    Returns
    -------
    prediction, error : float
        The error is that of ``B`` alone; both are NaN unless ``0 < phi < 0.84`` and
        ``eps > 0``.
    """
    basis = eq7_basis(phi, eps)
    return B * basis, B_err * basis


@dataclass(frozen=True)
class Prefactor:
    """A scaling prefactor with its error and where it comes from.

    Attributes
    ----------
    value, error : float
    source : str
        ``"phase_diagram"`` (read from the file) or ``"fitted here"``
        (:mod:`wetgran.reduce.scaling`).
    chi2 : float
        Chi-square of the fit (NaN if unknown).
    dof : int
        Degrees of freedom (-1 if unknown).
    """

    value: float
    error: float
    source: str
    chi2: float = math.nan
    dof: int = -1

    def chi2_text(self) -> str:
        """``"χ²/dof = 1.23 / 4"``, ``"χ² = 1.23"`` (dof unknown) or ``"χ² n/a"``."""
        if not math.isfinite(self.chi2):
            return "χ² n/a"
        if self.dof < 0:
            return f"χ² = {self.chi2:.2f}"
        return f"χ²/dof = {self.chi2:.2f} / {self.dof}"


FROM_FILE = "phase_diagram"
FITTED = "fitted here"


def _fit_points(ms: Sequence[Measurement]) -> list[Measurement]:
    """Measurements usable in the Eq. 6/7 fits: finite basis and a positive error."""
    return [m for m in ms if math.isfinite(m.eq7_basis) and math.isfinite(m.sigma_y)
            and m.has_error]


def _prefactor(fit: ScalingFit, source: str = FITTED) -> Prefactor:
    return Prefactor(fit.prefactor, fit.prefactor_err, source, fit.chi2, fit.dof)


def _group(ms: Sequence[Measurement], attr: str) -> dict[float, list[Measurement]]:
    groups: dict[float, list[Measurement]] = {}
    for m in ms:
        groups.setdefault(float(f"{getattr(m, attr):.10g}"), []).append(m)
    return dict(sorted(groups.items()))


@dataclass(frozen=True, eq=False)
class _Scaling:
    """The phase-diagram analysis shared by the figures and the markdown."""

    by_eps: dict[float, list[Measurement]]  # eps groups with >= 2 distinct phi
    by_phi: dict[float, list[Measurement]]  # phi groups with >= 2 distinct eps > 0
    K: dict[float, Prefactor]  # Eq. 6 prefactor by eps
    C: dict[float, Prefactor]  # sigma_y = C eps^(1/2) by phi
    exponent: dict[float, Prefactor]  # sigma_y = C eps^a by phi (>= 3 eps)
    B: Prefactor | None  # used in Fig. 5 (phase diagram, else fitted)
    B_refit: Prefactor | None  # always fitted here


def _scaling(ms: Sequence[Measurement], pd: PhaseDiagram | None) -> _Scaling:
    by_eps = {e: g for e, g in _group(ms, "eps").items() if len({m.phi for m in g}) >= 2}
    by_phi = {p: g for p, g in _group(ms, "phi").items()
              if len({m.eps for m in g if m.eps > 0}) >= 2}
    K: dict[float, Prefactor] = {}
    for eps, group in _group(ms, "eps").items():
        stored = pd.K_for(eps) if pd is not None else None
        points = _fit_points(group)
        if stored is not None:
            K[eps] = Prefactor(*stored, FROM_FILE)
        elif points and len({m.phi for m in group}) >= 2:
            K[eps] = _prefactor(fit_eq6([m.phi for m in points], [m.sigma_y for m in points],
                                        [m.sigma_y_err for m in points]))
    C: dict[float, Prefactor] = {}
    exponent: dict[float, Prefactor] = {}
    for phi, group in by_phi.items():
        points = _fit_points(group)
        if not points:
            continue
        b = fit_eq7([m.phi for m in points], [m.eps for m in points],
                    [m.sigma_y for m in points], [m.sigma_y_err for m in points])
        f = eq6_or_nan(phi)
        C[phi] = Prefactor(b.prefactor * f, b.prefactor_err * f, FITTED, b.chi2, b.dof)
        if len({m.eps for m in points}) >= 3:
            try:
                a = fit_eps_exponent([m.eps for m in points], [m.sigma_y for m in points],
                                     [m.sigma_y_err for m in points])
            except (ValueError, RuntimeError):
                continue
            exponent[phi] = Prefactor(a.params["exponent"], a.param_errors["exponent"],
                                      FITTED, a.chi2, a.dof)
    points = _fit_points(ms)
    refit = None
    if points:
        refit = _prefactor(fit_eq7([m.phi for m in points], [m.eps for m in points],
                                   [m.sigma_y for m in points], [m.sigma_y_err for m in points]))
    B = refit
    if pd is not None and math.isfinite(pd.B):
        B = Prefactor(pd.B, pd.B_err, FROM_FILE, pd.chi2)
    return _Scaling(by_eps, by_phi, K, C, exponent, B, refit)


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------


def _figure(ncols: int, width: float = 5.2, height: float = 4.3) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    return fig, list(fig.subplots(1, ncols, squeeze=False)[0])


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _style(i: int) -> tuple[str, str]:
    return GROUP_MARKERS[i % len(GROUP_MARKERS)], GROUP_COLORS[i % len(GROUP_COLORS)]


def _draw_fit(ax: Axes, fit: ComponentFit, rate: FloatArray, color: str,
              shift: float = 0.0, label: str | None = None) -> bool:
    """Draw the fitted model minus ``shift``: solid over the data, dashed below them."""
    if fit.problem is not None or rate.size == 0:
        return False
    lo, hi = float(np.min(rate)), float(np.max(rate))
    inside = np.geomspace(lo, hi, 200)
    below = np.geomspace(lo / EXTRAPOLATION, lo, 60)
    ax.plot(inside, fit.evaluate(inside) - shift, "-", color=color, lw=1.3, label=label)
    ax.plot(below, fit.evaluate(below) - shift, "--", color=color, lw=1.0)
    return True


def _errorbar(ax: Axes, x: ArrayLike, y: ArrayLike, yerr: ArrayLike | None, marker: str,
              color: str, label: str | None = None, open_marker: bool = False) -> None:
    ax.errorbar(x, y, yerr=yerr, fmt=marker, color=color, ms=5, capsize=2.5, lw=1.0,
                mfc="white" if open_marker else color, label=label)


def principal_path(m: Measurement) -> list[YieldStress]:
    """Principal stresses (Eq. 1) and sigma_y (Eq. 2) of the seed-averaged components at
    each rate of ``m`` (ladder order), with their errors propagated from the components'
    standard errors as if independent (no covariance is stored per rate)."""
    return [yield_stress({c: (float(m.values[c][i]), float(m.errors[c][i]))
                          for c in COMPONENTS})
            for i in range(len(m.rate))]


def von_mises_ellipse(sigma_y: float, n: int = 361) -> tuple[FloatArray, FloatArray]:
    """The curve sigma_1^2 + sigma_2^2 - sigma_1 sigma_2 = sigma_y^2 (Eq. 2), closed."""
    t = np.linspace(0.0, 2.0 * np.pi, n)
    a, b = np.cos(t), np.sin(t) / np.sqrt(3.0)
    return sigma_y * (a + b), sigma_y * (a - b)


def plot_fig1(m: Measurement, path: Path) -> Path:
    """The principal stresses approaching the yield surface as the rate falls (Fig. 1).

    One point per rate, coloured by the rate, with the errors of sigma_1 and sigma_2;
    the offsets (rate -> 0) as a star; the von Mises ellipse of the measured sigma_y,
    with dotted ellipses at sigma_y +- its error.
    """
    import matplotlib  # noqa: PLC0415  (colour map only)

    fig, axes = _figure(1, width=5.8, height=5.4)
    ax = axes[0]
    path_points = principal_path(m)
    rate = np.asarray(m.rate, dtype=float)
    norm = matplotlib.colors.LogNorm(vmin=float(np.min(rate)), vmax=float(np.max(rate)))
    cmap = matplotlib.colormaps["viridis"]
    for r, p in zip(rate, path_points, strict=True):
        ax.errorbar(p.sigma1, p.sigma2, xerr=p.sigma1_err, yerr=p.sigma2_err, fmt="o",
                    color=cmap(norm(r)), ms=5, capsize=2.5, lw=1.0)
    ax.plot([p.sigma1 for p in path_points], [p.sigma2 for p in path_points], "-",
            color="0.6", lw=0.8, zorder=0)
    st = m.stress
    if math.isfinite(st.sigma_y):
        ex, ey = von_mises_ellipse(st.sigma_y)
        ax.plot(ex, ey, "-", color="saddlebrown", lw=1.4,
                label=rf"yield surface, $\sigma_y$ = {format_pm(st.sigma_y, st.sigma_y_err)}")
        if math.isfinite(st.sigma_y_err) and st.sigma_y_err > 0:
            for sy in (st.sigma_y - st.sigma_y_err, st.sigma_y + st.sigma_y_err):
                ex, ey = von_mises_ellipse(sy)
                ax.plot(ex, ey, ":", color="saddlebrown", lw=0.8)
        ax.errorbar(st.sigma1, st.sigma2, xerr=st.sigma1_err, yerr=st.sigma2_err, fmt="*",
                    color="black", ms=11, capsize=2.5, lw=1.0,
                    label=r"offsets ($\dot\gamma \to 0$)")
    else:
        ax.text(0.5, 0.05, "no sigma_y: no yield surface drawn", transform=ax.transAxes,
                ha="center")
    ax.axhline(0.0, color="0.8", lw=0.6)
    ax.axvline(0.0, color="0.8", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    # the slow rates close to the yield surface, enlarged
    slow = path_points[len(path_points) // 2:]
    if math.isfinite(st.sigma_y) and slow:
        xs = [p.sigma1 for p in slow] + [st.sigma1]
        ys = [p.sigma2 for p in slow] + [st.sigma2]
        pad = 0.25 * max(max(xs) - min(xs), max(ys) - min(ys), 1e-3 * st.sigma_y)
        inset = ax.inset_axes((0.58, 0.05, 0.4, 0.4))
        for r, p in zip(rate[len(path_points) // 2:], slow, strict=True):
            inset.errorbar(p.sigma1, p.sigma2, xerr=p.sigma1_err, yerr=p.sigma2_err,
                           fmt="o", color=cmap(norm(r)), ms=4, capsize=2, lw=0.8)
        inset.errorbar(st.sigma1, st.sigma2, xerr=st.sigma1_err, yerr=st.sigma2_err,
                       fmt="*", color="black", ms=9, capsize=2, lw=0.8)
        for sy, ls in ((st.sigma_y, "-"), (st.sigma_y - st.sigma_y_err, ":"),
                       (st.sigma_y + st.sigma_y_err, ":")):
            if math.isfinite(sy):
                ex, ey = von_mises_ellipse(sy, n=3601)
                inset.plot(ex, ey, ls, color="saddlebrown", lw=1.0)
        inset.set_xlim(min(xs) - pad, max(xs) + pad)
        inset.set_ylim(min(ys) - pad, max(ys) + pad)
        inset.tick_params(labelsize="x-small")
        ax.indicate_inset_zoom(inset, edgecolor="0.5")
    ax.set_xlabel(rf"$\sigma_1$ {STRESS_UNIT}")
    ax.set_ylabel(rf"$\sigma_2$ {STRESS_UNIT}")
    if math.isfinite(st.sigma_y):
        ax.legend(fontsize="small", loc="upper left")
    bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax)
    bar.set_label(RATE_LABEL)
    fig.suptitle(f"Principal stresses toward the yield surface: {m.label}")
    return _save(fig, path)


def plot_fig2(m: Measurement, path: Path) -> Path:
    """Offset-subtracted components against the rate and ``T_G`` (paper, Fig. 2)."""
    fig, (ax, ax_t) = _figure(2)
    for comp in COMPONENTS:
        fit = m.fits.get(comp)
        if fit is None:
            continue
        marker, color = STYLE[comp]
        sym = SYMBOL[comp]
        _errorbar(ax, m.rate, m.values[comp] - fit.offset, m.errors[comp], marker, color,
                  label=f"{sym} − {sym}(0)")
        _draw_fit(ax, fit, m.rate, color, shift=fit.offset)
    ax.axhline(0.0, color="0.6", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel(RATE_LABEL)
    ax.set_ylabel(rf"$S - S_0$ {STRESS_UNIT}")
    ax.set_title("stress components minus offsets (lines: fits)", fontsize="medium")
    if m.fits:
        ax.legend(fontsize="small")
    else:
        ax.text(0.5, 0.5, "no offset fits stored", transform=ax.transAxes, ha="center")
    tg, tg_err = m.values.get("T_G"), m.errors.get("T_G")
    if tg is not None and tg_err is not None and np.any(tg > 0):
        keep = tg > 0
        _errorbar(ax_t, m.rate[keep], tg[keep], tg_err[keep], "o", "black")
        ax_t.set_xscale("log")
        ax_t.set_yscale("log")
    else:
        ax_t.text(0.5, 0.5, "no positive T_G stored", transform=ax_t.transAxes, ha="center")
    ax_t.set_xlabel(RATE_LABEL)
    ax_t.set_ylabel(TG_LABEL)
    ax_t.set_title("granular temperature (Fig. 2 inset)", fontsize="medium")
    fig.suptitle(f"Stress offsets and granular temperature: {m.label}")
    return _save(fig, path)


def plot_ladder(m: Measurement, path: Path) -> Path:
    """Raw components with the fits and the offsets: how the extrapolation was done."""
    fig, axes = _figure(3, width=4.6)
    for ax, comp in zip(axes, COMPONENTS, strict=True):
        marker, color = STYLE[comp]
        _errorbar(ax, m.rate, m.values[comp], m.errors[comp], marker, color, label="data")
        fit = m.fits.get(comp)
        if fit is not None:
            lo = float(np.min(m.rate))
            ax.axvspan(lo / EXTRAPOLATION, lo, color="0.93", zorder=0)
            drawn = _draw_fit(ax, fit, m.rate, color, label=f"fit: {fit.model}")
            ax.axhline(fit.offset, color="0.3", ls="-.", lw=1.0,
                       label=f"offset {format_pm(fit.offset, fit.offset_err)}")
            if math.isfinite(fit.offset_err):
                ax.axhspan(fit.offset - fit.offset_err, fit.offset + fit.offset_err,
                           color="0.5", alpha=0.2, lw=0)
            note = list(fit.flags) + ([] if drawn else ["curve not drawn: unknown model"])
            ax.set_title(f"{SYMBOL[comp]}: {fit.model}" + (f" — {', '.join(note)}" if note
                                                              else ""),
                         fontsize="medium", color="tab:red" if note else "black")
        else:
            ax.set_title(f"{SYMBOL[comp]}: no fit stored", fontsize="medium", color="tab:red")
        ax.set_xscale("log")
        ax.set_xlabel(RATE_LABEL)
        ax.set_ylabel(f"{SYMBOL[comp]} {STRESS_UNIT}")
        ax.legend(fontsize="small")
    fig.suptitle(f"Extrapolation to vanishing shear rate (shaded: below the slowest rate): "
                 f"{m.label}")
    return _save(fig, path)


def plot_energy_balance(m: Measurement, path: Path) -> Path:
    """Shear work over dissipation plus Delta U against the rate, per seed and combined."""
    fig, (ax,) = _figure(1, width=6.0, height=4.3)
    eb = m.energy_balance
    rate = np.array([b.rate for b in eb])
    per_seed = np.array([b.per_seed for b in eb]).T
    per_seed_err = np.array([b.per_seed_err for b in eb]).T
    n = per_seed.shape[0]
    ax.axhspan(1 - BALANCE_TOLERANCE, 1 + BALANCE_TOLERANCE, color="0.6", alpha=0.2, lw=0,
               label=f"1 ± {BALANCE_TOLERANCE:g}")
    ax.axhline(1.0, color="0.4", lw=1.0)
    for i in range(n):
        shift = 1.0 + 0.04 * (i - (n - 1) / 2)  # spread the seeds along log(rate)
        _errorbar(ax, rate * shift, per_seed[i], per_seed_err[i], "o", "0.55",
                  label="per seed" if i == 0 else None, open_marker=True)
    ratio = np.array([b.ratio for b in eb])
    error = np.array([b.error for b in eb])
    flagged = np.array([b.flagged for b in eb], dtype=bool)
    for sel, color, label in ((~flagged, "black", f"combined ({n} seeds)"),
                              (flagged, "tab:red", "flagged energy_imbalance")):
        if np.any(sel):
            _errorbar(ax, rate[sel], ratio[sel], error[sel], "s", color, label=label)
    ax.set_xscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())  # label the rates of the ladder only
    ax.set_xticks(rate, [f"{r:g}" for r in rate])
    ax.set_xlabel(RATE_LABEL)
    ax.set_ylabel(r"$-\dot\gamma A \int S_{xy}\,dt \,/\, (D + \Delta U)$")
    missing = eb[0].missing if eb else ()
    note = f" (missing: {', '.join(missing)})" if missing else ""
    ax.set_title("shear work / (rupture dissipation + ΔU)" + note, fontsize="medium")
    ax.legend(fontsize="small")
    fig.suptitle(f"Energy balance: {m.label}")
    return _save(fig, path)


def read_profiles(rf: ResultsFile, m: Measurement) -> list[dict[str, Any]]:
    """Velocity profile at the slowest rate of every run of ``m`` that stored one.

    Returns one dict per run: ``y`` and ``vx`` (bin centres and mean v_x),
    ``rate``, ``max_deviation`` and ``banded``, as :mod:`wetgran.analyse.trajectory`
    wrote them.
    """
    profiles = []
    for run_id in m.run_ids:
        stored = rf.read_run(run_id)["data"].get("profile") or {}
        if stored:
            profiles.append(dict(stored[sorted(stored)[-1]]))
    return profiles


def plot_profiles(m: Measurement, profiles: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """v_x(y) at the slowest rate, per run, against the imposed linear profile.

    Both axes are scaled by the box: y / L_y and (v_x - <v_x>) / (rate L_y), so a
    homogeneous shear flow is the diagonal; a banded flow has flat parts
    (bands moving as blocks) joined by steep ones (the shear bands).
    """
    fig, (ax,) = _figure(1, width=5.6, height=4.3)
    ly = m.length
    ax.plot([0, 1], [-0.5, 0.5], color="0.4", lw=1.0, label="imposed shear")
    labelled: set[str] = set()
    for prof in profiles:
        y, vx = np.asarray(prof["y"], float), np.asarray(prof["vx"], float)
        u = (vx - np.nanmean(vx)) / (float(prof["rate"]) * ly)
        label = "banded runs" if bool(prof.get("banded", False)) else "runs not banded"
        ax.plot(y / ly, u, "o-", ms=3, lw=1.0, alpha=0.8,
                color="tab:purple" if label == "banded runs" else "0.6",
                label=None if label in labelled else label)
        labelled.add(label)
    ax.set_xlabel(r"$y / L_y$")
    ax.set_ylabel(r"$(v_x - \langle v_x \rangle) / (\dot\gamma L_y)$")
    if profiles:
        ax.set_title(f"slowest rate {float(profiles[0]['rate']):g} /τ", fontsize="medium")
    ax.legend(fontsize="small")
    fig.suptitle(f"Velocity profiles: {m.label}")
    return _save(fig, path)


def _flagged(m: Measurement) -> bool:
    return bool(m.all_flags)


def _scatter_groups(ax: Axes, groups: Mapping[float, Sequence[Measurement]], x: str,
                    y: Callable[[Measurement], float], yerr: Callable[[Measurement], float],
                    label: Callable[[float], str], dodge: float = 0.0) -> None:
    """One errorbar series per group; flagged measurements with open symbols.

    Group ``i`` of ``n`` is shifted by ``dodge * (i - (n - 1) / 2)`` along x.
    """
    for i, (value, group) in enumerate(groups.items()):
        marker, color = _style(i)
        shift = dodge * (i - (len(groups) - 1) / 2)
        for flagged in (False, True):
            sub = [m for m in group if _flagged(m) == flagged]
            if sub:
                _errorbar(ax, [getattr(m, x) + shift for m in sub], [y(m) for m in sub],
                          [yerr(m) for m in sub], marker, color,
                          label=label(value) if not flagged or len(sub) == len(group) else None,
                          open_marker=flagged)
    if any(_flagged(m) for g in groups.values() for m in g):
        ax.plot([], [], "o", color="0.3", mfc="white", ls="none", label="open: flagged")


def plot_sigma_phi(sc: _Scaling, path: Path) -> Path:
    """``sigma_y(phi)`` per ``eps`` with the Eq. 6 fits (paper, Fig. 3 with inset)."""
    fig, (ax, ax_r) = _figure(2)
    ms = [m for g in sc.by_eps.values() for m in g]
    _scatter_groups(ax, sc.by_eps, "phi", lambda m: m.sigma_y, lambda m: m.sigma_y_err,
                    lambda e: f"ε = {e:g}")
    finite = {e: [m for m in g if math.isfinite(eq6_or_nan(m.phi))] for e, g in sc.by_eps.items()}
    _scatter_groups(ax_r, finite, "phi", lambda m: m.sigma_y / eq6_or_nan(m.phi),
                    lambda m: m.sigma_y_err / eq6_or_nan(m.phi), lambda e: f"ε = {e:g}")
    phis = [m.phi for m in ms if math.isfinite(eq6_or_nan(m.phi))]
    if phis:
        lo, hi = max(0.01, min(phis) - 0.03), max(phis) + 0.6 * (PHI_RCP - max(phis))
        grid = np.linspace(lo, hi, 200)
        for i, eps in enumerate(sc.by_eps):
            k = sc.K.get(eps)
            if k is None:
                continue
            _, color = _style(i)
            ax.plot(grid, k.value * np.asarray(eq6_scaling(grid)), "-", color=color, lw=1.2,
                    label=f"Eq. 6, K = {format_pm(k.value, k.error)}")
            ax_r.axhline(k.value, color=color, lw=1.0)
            if math.isfinite(k.error):
                ax_r.axhspan(k.value - k.error, k.value + k.error, color=color, alpha=0.12, lw=0)
    ax.axvline(PHI_RCP, color="0.5", ls=":", lw=1.0, label=f"φ_rcp = {PHI_RCP:g}")
    ax.set_xlabel("packing fraction φ")
    ax.set_ylabel(rf"yield stress $\sigma_y$ {STRESS_UNIT}")
    ax.legend(fontsize="small")
    ax_r.set_xlabel("packing fraction φ")
    ax_r.set_ylabel(r"$\sigma_y\,[(\phi_{rcp}-\phi)/\phi]^{2/3}/\phi^2$ " + STRESS_UNIT)
    ax_r.set_title("Fig. 3 inset: constant if Eq. 6 holds", fontsize="medium")
    fig.suptitle(f"Yield stress against packing fraction: {_set_label('φ', [m.phi for m in ms])}"
                 f", {_set_label('ε', sc.by_eps)}, {_set_label('L', [m.length for m in ms])}")
    return _save(fig, path)


def plot_sigma_eps(sc: _Scaling, path: Path) -> Path:
    """``sigma_y(eps)`` per ``phi`` with the ``eps**(1/2)`` lines (paper, Fig. 4 with inset)."""
    fig, (ax, ax_r) = _figure(2)
    groups = {p: [m for m in g if m.eps > 0 and m.sigma_y > 0] for p, g in sc.by_phi.items()}
    ms = [m for g in groups.values() for m in g]

    def label(phi: float) -> str:
        a = sc.exponent.get(phi)
        return f"φ = {phi:g}" + ("" if a is None else f" (a = {format_pm(a.value, a.error)})")

    _scatter_groups(ax, groups, "eps", lambda m: m.sigma_y, lambda m: m.sigma_y_err, label)
    _scatter_groups(ax_r, groups, "eps", lambda m: m.sigma_y / math.sqrt(m.eps),
                    lambda m: m.sigma_y_err / math.sqrt(m.eps), lambda p: f"φ = {p:g}")
    if ms:
        eps = [m.eps for m in ms]
        grid = np.geomspace(min(eps) / 2.0, max(eps) * 2.0, 100)
        for i, phi in enumerate(groups):
            c = sc.C.get(phi)
            if c is None:
                continue
            _, color = _style(i)
            ax.plot(grid, c.value * np.sqrt(grid), "-", color=color, lw=1.2,
                    label=rf"{format_pm(c.value, c.error)} $\varepsilon^{{1/2}}$")
            ax_r.axhline(c.value, color=color, lw=1.0)
            if math.isfinite(c.error):
                ax_r.axhspan(c.value - c.error, c.value + c.error, color=color, alpha=0.12, lw=0)
    for a in (ax, ax_r):
        a.set_xscale("log")
        a.set_xlabel(r"capillary bridge energy $\varepsilon$ [$F_c\,D$]")
    ax.set_yscale("log")
    ax.set_ylabel(rf"yield stress $\sigma_y$ {STRESS_UNIT}")
    ax.legend(fontsize="small")
    ax_r.set_ylabel(r"$\sigma_y/\varepsilon^{1/2}$ [$F_c^{1/2}D^{-3/2}$]")
    ax_r.set_title(r"Fig. 4 inset: constant if $\sigma_y \propto \varepsilon^{1/2}$",
                   fontsize="medium")
    fig.suptitle(f"Yield stress against capillary energy: {_set_label('φ', groups)}, "
                 f"{_set_label('ε', [m.eps for m in ms])}, "
                 f"{_set_label('L', [m.length for m in ms])}")
    return _save(fig, path)


def plot_collapse(ms: Sequence[Measurement], sc: _Scaling, path: Path) -> Path:
    """``sigma_y / (eps**(1/2) eq6_scaling(phi))`` of all measurements (paper, Fig. 5)."""
    fig, (ax,) = _figure(1, width=6.4, height=4.6)
    points = [m for m in ms if math.isfinite(m.eq7_basis)]
    groups = _group(points, "eps")
    phis = [m.phi for m in points]
    dodge = 0.01 * (max(phis) - min(phis) or 0.1) if len(groups) > 1 else 0.0
    _scatter_groups(ax, groups, "phi", lambda m: m.sigma_y / m.eq7_basis,
                    lambda m: m.sigma_y_err / m.eq7_basis, lambda e: f"ε = {e:g}", dodge)
    ax.axhspan(PAPER_B - PAPER_B_ERR, PAPER_B + PAPER_B_ERR, color="0.6", alpha=0.25, lw=0,
               label=f"paper: B = {format_pm(PAPER_B, PAPER_B_ERR)}")
    ax.axhline(PAPER_B, color="0.4", lw=1.0)
    if sc.B is not None:
        ax.axhline(sc.B.value, color="tab:green", lw=1.5,
                   label=f"B = {format_pm(sc.B.value, sc.B.error)} ({sc.B.source})")
        if math.isfinite(sc.B.error):
            ax.axhspan(sc.B.value - sc.B.error, sc.B.value + sc.B.error, color="tab:green",
                       alpha=0.15, lw=0)
    ax.set_xlabel("packing fraction φ" + (f" (ε series shifted by {dodge:.2g} for visibility)"
                                          if dodge else ""))
    ax.set_ylabel(r"$\sigma_y / [\varepsilon^{1/2} (\phi/(\phi_{rcp}-\phi))^{2/3} \phi^2]$"
                  r" [$F_c^{1/2}D^{-3/2}$]")
    ax.legend(fontsize="small")
    fig.suptitle(f"Collapse onto Eq. 7: {_set_label('φ', [m.phi for m in points])}, "
                 f"{_set_label('ε', [m.eps for m in points])}, "
                 f"{_set_label('L', [m.length for m in points])}", fontsize="medium")
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# markdown
# --------------------------------------------------------------------------------------


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _measurement_rows(ms: Sequence[Measurement]) -> list[list[str]]:
    rows = []
    for m in ms:
        offsets = [format_pm(m.fits[c].offset, m.fits[c].offset_err) if c in m.fits else "—"
                   for c in COMPONENTS]
        models = " / ".join(m.fits[c].model if c in m.fits else "—" for c in COMPONENTS)
        rows.append([m.key, f"{m.phi:g}", f"{m.eps:g}", f"{m.length:g}", str(m.n_seeds),
                     format_pm(m.sigma_y, m.sigma_y_err),
                     format_pm(m.stress.sigma1, m.stress.sigma1_err),
                     format_pm(m.stress.sigma2, m.stress.sigma2_err), *offsets, models,
                     ", ".join(m.all_flags) or "—"])
    return rows


def _eq7_rows(ms: Sequence[Measurement]) -> list[list[str]]:
    rows = []
    for m in ms:
        pred, pred_err = eq7_prediction(m.phi, m.eps)
        delta = m.sigma_y - pred
        z_meas = delta / m.sigma_y_err if m.has_error else math.nan
        z_total = delta / math.hypot(m.sigma_y_err if m.has_error else 0.0, pred_err)
        b_meas = m.sigma_y / m.eq7_basis
        b_err = m.sigma_y_err / m.eq7_basis
        rows.append([m.key, f"{m.phi:g}", f"{m.eps:g}", f"{m.length:g}",
                     format_pm(m.sigma_y, m.sigma_y_err), format_pm(pred, pred_err),
                     _num(m.sigma_y / pred, ".3f"), _num(z_meas, "+.2f"),
                     _num(z_total, "+.2f"), format_pm(b_meas, b_err)])
    return rows


def _energy_lines(ms: Sequence[Measurement]) -> list[str]:
    lines = ["R = shear work / (rupture dissipation + ΔU) over the stationary window of each "
             "rate, with ΔU the change of the kinetic (relative to the shear profile) and "
             "potential energy: 1 without a free parameter if the stress is per area and the "
             "only dissipation is ε per rupture. Error: seed scatter, never below the "
             f"combined blocking errors. Flagged `energy_imbalance@<rate>` when |R − 1| > "
             f"{BALANCE_TOLERANCE:g} + {BALANCE_SIGMAS:g}·error.", ""]
    rows = []
    for m in ms:
        for b in m.energy_balance:
            seeds = ", ".join(_num(v, ".3f") for v in b.per_seed)
            rows.append([m.key, f"{b.rate:g}", format_pm(b.ratio, b.error), str(b.n_seeds),
                         seeds, "energy_imbalance" if b.flagged else "—",
                         ", ".join(b.missing) or "—"])
    if rows:
        lines += _table(["key", "rate", "R", "seeds", "R per seed", "flag", "missing terms"],
                        rows)
    without = [m.key for m in ms if not m.energy_balance]
    if without:
        lines += ["", f"No energy balance stored for {', '.join(without)} (written before it "
                  "existed): rerun the same 'wetgran measure' or 'wetgran sweep' command to "
                  "add it from the stored runs."]
    return lines


def _prefactor_text(p: Prefactor | None) -> str:
    if p is None:
        return (f"n/a (no measurement with 0 < φ < {PHI_RCP:g}, ε > 0 and a positive σ_y "
                "error)")
    return f"{format_pm(p.value, p.error)} ({p.source}; {p.chi2_text()})"


def _versions_section(runs: Sequence[RunInfo], ms: Sequence[Measurement]) -> list[str]:
    if not runs:
        return ["No runs are stored in the file."]
    sets: list[tuple[Mapping[str, str], list[str]]] = []
    for run in runs:
        for versions, ids in sets:
            if versions == run.versions:
                ids.append(run.run_id)
                break
        else:
            sets.append((run.versions, [run.run_id]))
    names: list[str] = []
    for versions, _ in sets:
        names += [k for k in versions if k not in names]
    header = ["software", *(f"set {i + 1} ({len(ids)} runs)" for i, (_, ids) in enumerate(sets))]
    lines = [f"{len(runs)} runs in the file, {len(sets)} distinct set(s) of versions.", ""]
    if len(sets) > 1:
        lines += ["**The runs were produced with different software versions.**", ""]
    lines += _table(header, ([n, *(v.get(n, "—") for v, _ in sets)] for n in names))
    lines.append("")
    by_run = {r.run_id: r for r in runs}
    for i, (_, ids) in enumerate(sets):
        keys = sorted({m.key for m in ms if set(m.run_ids) & set(ids)})
        shown = ", ".join(f"`{r}`" for r in ids[:10]) + (f" and {len(ids) - 10} more"
                                                         if len(ids) > 10 else "")
        times = sorted(by_run[r].finished_utc for r in ids)
        span = times[0] if times[0] == times[-1] else f"{times[0]} to {times[-1]}"
        lines.append(f"- set {i + 1}: runs {shown}; finished {span}; "
                     f"measurements: {', '.join(keys) or '—'}")
    return lines


def _notes(ms: Sequence[Measurement], runs: Sequence[RunInfo]) -> list[str]:
    notes = []
    stored = {r.run_id for r in runs}
    for m in ms:
        for comp in COMPONENTS:
            fit = m.fits.get(comp)
            if fit is None:
                notes.append(f"{m.key}: no fit stored for {comp}; its offset is unknown and "
                             "it is missing from Fig. 2.")
            elif fit.problem is not None:
                notes.append(f"{m.key}: {comp} fit curve not drawn ({fit.problem}).")
        if not math.isfinite(m.eq7_basis):
            notes.append(f"{m.key}: outside the domain of Eqs. 6/7 (needs 0 < φ < "
                         f"{PHI_RCP:g} and ε > 0); left out of the scaling fits and Fig. 5.")
        elif not m.has_error:
            notes.append(f"{m.key}: σ_y has no positive error; left out of the scaling fits.")
        missing = [r for r in m.run_ids if r not in stored]
        if missing:
            notes.append(f"{m.key}: {len(missing)} of its {len(m.run_ids)} runs are not in the "
                         f"file ({', '.join(missing[:5])}{', …' if len(missing) > 5 else ''}).")
    if any(_flagged(m) for m in ms):
        notes.append("Flagged measurements are drawn with open symbols in Figs. 3–5 and are "
                     "included in the fits made here.")
    return notes


def _markdown(source: Path, ms: Sequence[Measurement], pd: PhaseDiagram | None,
              sc: _Scaling, runs: Sequence[RunInfo], figures: Sequence[Path],
              outdir: Path) -> str:
    lines = [f"# wetgran report: {source.name}", "",
             f"Source: `{source}` — {len(ms)} measurement(s), {len(runs)} run(s). "
             "Stresses in F_c/D, shear rates in τ⁻¹.", "",
             "## Measurements", ""]
    lines += _table(["key", "φ", "ε", "L", "seeds", "σ_y", "σ₁", "σ₂", "S_xx(0)", "S_yy(0)",
                     "S_xy(0)", "model (xx / yy / xy)", "flags"], _measurement_rows(ms))
    lines += ["", "σ_y: von Mises yield stress (Eq. 2) of the offsets; σ₁ ≥ σ₂: principal "
              "stresses (Eq. 1); S(0): offsets extrapolated to γ̇ → 0 with the model given.",
              "", "## Comparison with Eq. 7", "",
              f"Eq. 7: σ_y ≃ B ε^(1/2) (φ/(φ_rcp − φ))^(2/3) φ² with φ_rcp = {PHI_RCP:g} and the "
              f"paper's B = {format_pm(PAPER_B, PAPER_B_ERR)}. Δ = σ_y − prediction; "
              "Δ/err(σ_y) uses the measurement's standard error alone, Δ/err(total) = "
              "Δ/√(err(σ_y)² + err(prediction)²) also the paper's uncertainty of B; "
              "B_meas = σ_y/(ε^(1/2) (φ/(φ_rcp − φ))^(2/3) φ²).", ""]
    lines += _table(["key", "φ", "ε", "L", "σ_y", f"Eq. 7 (B = {PAPER_B:g} ± {PAPER_B_ERR:g})",
                     "σ_y / Eq. 7", "Δ/err(σ_y)", "Δ/err(total)", "B_meas"], _eq7_rows(ms))
    lines += [""]
    b = sc.B
    lines.append(f"- B used in Fig. 5: {_prefactor_text(b)}")
    if b is not None:
        z = (b.value - PAPER_B) / math.hypot(b.error if math.isfinite(b.error) else 0.0,
                                             PAPER_B_ERR)
        lines.append(f"- deviation from the paper: (B − {PAPER_B:g})/√(err(B)² + "
                     f"{PAPER_B_ERR:g}²) = {_num(z, '+.2f')}")
    if pd is not None and sc.B_refit is not None:
        lines.append(f"- B refitted here from the measurements: {_prefactor_text(sc.B_refit)}")
    lines += ["", "## Energy balance", ""]
    lines += _energy_lines(ms)
    lines += ["", "## Phase diagram", ""]
    if pd is None:
        lines.append("No `/phase_diagram` group in the file (written by 'wetgran sweep'); the "
                     "prefactors below are fitted here with wetgran.fitting.")
    else:
        lines.append(f"From `/phase_diagram`: Eq. 7 B = {format_pm(pd.B, pd.B_err)}, "
                     f"χ² = {_num(pd.chi2, '.2f')}.")
    lines.append("")
    if sc.K:
        lines += ["Eq. 6, σ_y = K (φ/(φ_rcp − φ))^(2/3) φ² at fixed ε:", ""]
        lines += _table(["ε", "K", "K / √ε", "source", "fit"],
                        ([f"{e:g}", format_pm(k.value, k.error),
                          format_pm(k.value / math.sqrt(e), k.error / math.sqrt(e))
                          if e > 0 else "n/a", k.source, k.chi2_text()]
                         for e, k in sc.K.items()))
        lines.append("")
    if sc.C:
        lines += ["σ_y = C ε^(1/2) at fixed φ (and the free exponent a of σ_y = C ε^a, paper: "
                  "a = 1/2, with at least 3 values of ε):", ""]
        rows = []
        for phi, c in sc.C.items():
            a = sc.exponent.get(phi)
            rows.append([f"{phi:g}", format_pm(c.value, c.error), c.chi2_text(),
                         "—" if a is None else format_pm(a.value, a.error),
                         "—" if a is None else _num((a.value - 0.5) / a.error, "+.2f")])
        lines += _table(["φ", "C", "fit", "a", "(a − 1/2)/err"], rows)
        lines.append("")
    lines += ["## Software versions", ""]
    lines += _versions_section(runs, ms)
    lines += ["", "## Figures", ""]
    lines += [f"- [{f.name}]({f.relative_to(outdir).as_posix()})" for f in figures]
    notes = _notes(ms, runs)
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# the phase diagram in the (phi, eps) plane and Eq. 7 with free exponents
# --------------------------------------------------------------------------------------


def _has_number(m: Measurement) -> bool:
    return math.isfinite(m.sigma_y) and m.sigma_y > 0


def _spans_phase_plane(ms: Sequence[Measurement]) -> bool:
    """At least two ``phi`` and two ``eps > 0``: a plane to draw."""
    return len({m.phi for m in ms}) >= 2 and len({m.eps for m in ms if m.eps > 0}) >= 2


def _point_class(m: Measurement) -> str:
    """``"banded"``, ``"no number"``, ``"flagged"`` or ``"clean"`` (marker of the map)."""
    if SHEAR_BANDING in m.all_flags:
        return "banded"
    if not _has_number(m):
        return "no number"
    return "flagged" if m.all_flags else "clean"


POINT_STYLE = {
    "clean": dict(marker="o", color="black", mfc="black", ms=6, label="measured σ_y"),
    "flagged": dict(marker="o", color="black", mfc="white", ms=6,
                    label="measured σ_y, flagged (e.g. not_stationary, poor_fit)"),
    "no number": dict(marker="X", color="tab:red", mfc="tab:red", ms=9,
                      label="no σ_y (no plateau, or a failed run)"),
    "banded": dict(marker="^", color="tab:purple", mfc="white", ms=9, mew=2.0,
                   label="shear banding (no σ_y)"),
}
"""Marker of each class of point in :func:`plot_phase_map`."""


def plot_phase_map(ms: Sequence[Measurement], path: Path) -> Path:
    """The jamming phase diagram: ``sigma_y`` over the ``(phi, eps)`` plane.

    ``log10 sigma_y`` is interpolated linearly over a Delaunay triangulation of the
    points with a number in the ``(phi, log10 eps)`` plane (no extrapolation beyond
    their hull; shear-banded points are left out) and drawn as filled contours with a
    logarithmic colour scale (values in the JSON export and the report table); every
    measured point is marked, those without a number or with flags distinctly, and
    ``phi_rcp`` is drawn as a vertical line.
    """
    fig, (ax,) = _figure(1, width=6.4, height=5.6)
    points = [m for m in ms if m.eps > 0]
    good = [m for m in points if _has_number(m) and _point_class(m) != "banded"]
    if len(good) >= 3:
        x = np.array([m.phi for m in good])
        y = np.log10([m.eps for m in good])
        z = np.array([m.sigma_y for m in good])
        levels = np.geomspace(z.min(), z.max(), 13) if z.max() > z.min() else None
        try:
            interp = LinearTriInterpolator(Triangulation(x, y), np.log10(z))
        except (ValueError, RuntimeError):  # all points on one line: no plane to fill
            interp = None
        if interp is not None and levels is not None:
            gx, gy = np.meshgrid(np.linspace(x.min(), x.max(), 200),
                                 np.linspace(y.min(), y.max(), 200))
            logz = interp(gx, gy)  # masked outside the hull of the points
            filled = ax.contourf(gx, 10**gy, logz, levels=np.log10(levels), cmap="viridis")
            lines = ax.contour(gx, 10**gy, logz, levels=np.log10(levels[1:-1:2]),
                               colors="white", linewidths=0.7, linestyles="solid")
            ax.clabel(lines, fmt=lambda v: f"{10**v:.2g}", fontsize="x-small")
            bar = fig.colorbar(filled, ax=ax)
            bar.set_label(rf"yield stress $\sigma_y$ {STRESS_UNIT} (log scale)")
            ticks = np.log10(levels[::2])
            bar.set_ticks(ticks, labels=[f"{10**t:.2g}" for t in ticks])
    for cls, style in POINT_STYLE.items():
        sub = [m for m in points if _point_class(m) == cls]
        if sub:
            ax.plot([m.phi for m in sub], [m.eps for m in sub], ls="none", **style)
    phis = [m.phi for m in points]
    ax.axvline(PHI_RCP, color="0.3", ls=":", lw=1.2, label=f"φ_rcp = {PHI_RCP:g} (jamming)")
    ax.set_xlim(min(phis) - 0.02, max(max(phis), PHI_RCP) + 0.02)
    epss = [m.eps for m in points]
    ax.set_yscale("log")
    ax.set_ylim(min(epss) / 1.3, max(epss) * 1.3)
    ax.set_xlabel("packing fraction φ")
    ax.set_ylabel(r"capillary bridge energy $\varepsilon$ [$F_c\,D$]")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize="x-small")
    fig.suptitle(f"Jamming phase diagram: σ_y over (φ, ε), {len(good)} of {len(points)} "
                 f"points with a number, {_set_label('L', [m.length for m in points])}",
                 fontsize="medium")
    return _save(fig, path)


def _free_exponent_section(ms: Sequence[Measurement]) -> str:
    """Markdown: B of Eq. 7 and the fits of Eq. 7 with free exponents (and free phi_rcp)."""
    fits = scaling_fits([{"key": m.key, "phi": m.phi, "eps": m.eps, "sigma_y": m.sigma_y,
                          "sigma_y_err": m.sigma_y_err, "flags": list(m.all_flags)}
                         for m in ms])
    lines = ["", "## Eq. 7 with free exponents", "",
             "σ_y = B ε^a (φ/(φ_rcp − φ))^b φ², one weighted nonlinear fit over all points "
             "with a yield stress (flagged ones included, shear-banded ones left out); "
             f"paper: a = 1/2, b = 2/3, φ_rcp = {PHI_RCP:g}. Errors are statistical, multiplied by "
             "√(χ²/dof) where that exceeds 1 (column 'scale'); z = (value − paper)/error.", ""]
    rows = []
    for name, label in (("eq7", "Eq. 7 (a = 1/2, b = 2/3)"),
                        ("free_exponents", "a, b free"),
                        ("free_exponents_phi_rcp", "a, b, φ_rcp free")):
        fit = fits.get(name)
        if fit is None:
            rows.append([label, "—", "—", "—", "—", "—", "—", "—", "—",
                         fits["not_fitted"].get(name, "not fitted")])
            continue
        params, errs = fit["params"], fit["errors_scaled"]

        def cell(p: str, params: Mapping[str, Any] = params,
                 errs: Mapping[str, Any] = errs) -> str:
            return format_pm(params[p], errs[p]) if p in params else "—"

        def z(p: str, ref: float, params: Mapping[str, Any] = params,
              errs: Mapping[str, Any] = errs) -> str:
            return _num((params[p] - ref) / errs[p], "+.2f") if p in params else "—"

        rows.append([label, cell("prefactor"), cell("eps_exponent"), cell("phi_exponent"),
                     cell("phi_rcp") if "phi_rcp" in params else f"{PHI_RCP:g} (fixed)",
                     f"{_num(fit['chi2'], '.2f')} / {fit['dof']}", _num(fit["error_scale"], ".2f"),
                     z("eps_exponent", 0.5), z("phi_exponent", 2.0 / 3.0),
                     f"{len(fit['points'])} points"])
    lines += _table(["fit", "B", "a", "b", "φ_rcp", "χ²/dof", "scale", "z(a)", "z(b)", "note"],
                    rows)
    return "\n".join(lines) + "\n"


def _read_source(path: str | Path) -> tuple[Path, list[Measurement], PhaseDiagram | None,
                                             list[RunInfo]]:
    """Measurements, phase-diagram fit and runs of a results file or a ``.json`` export."""
    if Path(path).suffix.lower() == ".json":
        doc = load_phase_json(path)
        return doc.path, doc.measurements, doc.phase_diagram, doc.runs
    return read_results(path)


# --------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReportResult:
    """Files written by :func:`make_report`.

    Attributes
    ----------
    figures : list[Path]
        PNG figures in the order they were made.
    markdown : Path
        The ``report.md``.
    """

    figures: list[Path]
    markdown: Path


def make_report(path: str | Path, outdir: str | Path) -> ReportResult:
    """Write the figures (paper, Figs. 2--5) and ``report.md`` of a results file.

    Parameters
    ----------
    path
        Results file written by :class:`wetgran.storage.ResultsFile`, or a ``.json``
        phase-diagram document written by :func:`wetgran.phase_data.export_phase_diagram`.
    outdir
        Output directory (created if missing; existing figures are overwritten).

    Returns
    -------
    ReportResult

    Raises
    ------
    ResultsFileError
        If the file is missing, not a wetgran results file, or a measurement lacks a
        required entry.
    ValueError
        If the file has no measurements.
    """
    source, ms, pd, runs = _read_source(path)
    sc = _scaling(ms, pd)
    # per-run velocity profiles live in the HDF5 file only (the JSON export has no runs)
    rf = None if Path(path).suffix.lower() == ".json" else ResultsFile(path)

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[Path] = []
    slugs: set[str] = set()
    for m in ms:
        slug = _slug(m.key)
        while slug in slugs:
            slug += "_"
        slugs.add(slug)
        figures.append(plot_fig1(m, out / f"fig1_{slug}.png"))
        figures.append(plot_fig2(m, out / f"fig2_{slug}.png"))
        figures.append(plot_ladder(m, out / f"fig_ladder_{slug}.png"))
        if m.energy_balance:
            figures.append(plot_energy_balance(m, out / f"fig_energy_{slug}.png"))
        profiles = read_profiles(rf, m) if rf is not None else []
        if profiles:
            figures.append(plot_profiles(m, profiles, out / f"fig_profile_{slug}.png"))
    if sc.by_eps:
        figures.append(plot_sigma_phi(sc, out / "fig3_sigma_phi.png"))
    if sc.by_phi:
        figures.append(plot_sigma_eps(sc, out / "fig4_sigma_eps.png"))
    if len(ms) >= 2:
        figures.append(plot_collapse(ms, sc, out / "fig5_collapse.png"))
    if _spans_phase_plane(ms):
        figures.append(plot_phase_map(ms, out / "fig_phase_diagram.png"))
    markdown = out / "report.md"
    markdown.write_text(_markdown(source, ms, pd, sc, runs, figures, out)
                        + _free_exponent_section(ms), encoding="utf-8")
    return ReportResult(figures, markdown)

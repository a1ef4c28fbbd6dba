"""The figures of the report (paper, Figs. 1--5, and the diagnostics of a measurement).

Every figure is drawn with :class:`matplotlib.figure.Figure` and saved through the Agg
canvas, without ``pyplot``: no global state is touched and no display is needed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import NullFormatter
from matplotlib.tri import LinearTriInterpolator, Triangulation
from numpy.typing import ArrayLike

from ..analyse.balance import BALANCE_TOLERANCE
from ..analyse.banding import FRAME_COUNT, FRAME_STRAIN, FRAME_VX, band_width, mean_profile
from ..constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from ..flags import SHEAR_BANDING
from ..reduce.scaling import eq6_or_nan, eq6_scaling
from ..reduce.stress import COMPONENTS, YieldStress, yield_stress
from ..results.schema import ComponentFit, FloatArray, Measurement
from ..storage import ResultsFile
from .common import Scaling, format_pm, group_by, is_flagged

__all__ = [
    "ABOVE_ONSET_GID",
    "ABOVE_ONSET_LABEL",
    "DPI",
    "ONSET_GID",
    "REGIONS",
    "plot_collapse",
    "plot_energy_balance",
    "plot_fig1",
    "plot_fig2",
    "plot_ladder",
    "plot_phase_map",
    "plot_profiles",
    "plot_rate_profiles",
    "plot_sigma_eps",
    "plot_sigma_phi",
    "principal_path",
    "point_region",
    "read_profiles",
    "read_rate_profiles",
    "von_mises_ellipse",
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
ABOVE_ONSET_LABEL = "above the banding onset (open, dashed bars)"
"""Legend entry of the yield stresses fitted above the banding onset (Figs. 3 and 4)."""
ABOVE_ONSET_GID = "above_onset"
"""``gid`` of their markers (one artist per point)."""
ONSET_GID = "onset"
"""``gid`` of the onset annotations of the phase map."""


def _set_label(symbol: str, values: Iterable[float]) -> str:
    """``"L = 20"`` for one distinct value, ``"L ∈ {20, 40}"`` for several, ``"φ 0.45 ...
    0.82 (12 values)"`` for more than four (a title the figure's width holds)."""
    distinct = sorted({float(v) for v in values})
    if len(distinct) == 1:
        return f"{symbol} = {distinct[0]:g}"
    if len(distinct) > 4:
        return f"{symbol} {distinct[0]:g} ... {distinct[-1]:g} ({len(distinct)} values)"
    return f"{symbol} ∈ {{{', '.join(f'{v:g}' for v in distinct)}}}"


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


def read_rate_profiles(rf: ResultsFile, m: Measurement, seed: int | None = None
                       ) -> list[dict[str, Any]]:
    """The time-averaged velocity profile of one run of ``m`` at each of its rates.

    The run is that of ``seed``, else the first with per-frame profiles (the bands of
    different seeds sit at different heights: a seed average would smear them).  Per
    rate, fast to slow: ``rate``, ``y`` (bin centres), ``vx`` (the count-weighted mean
    over the frames after the ladder's ``transient_strain``), ``width``
    (:func:`wetgran.analyse.banding.band_width`) and the ``seed``; empty when no run of
    ``m`` stored per-frame profiles.
    """
    for run_id, run_seed in zip(m.run_ids, m.seeds or (None,) * len(m.run_ids), strict=True):
        if seed is not None and run_seed != seed:
            continue
        run = rf.read_run(run_id)
        transient = float(run["params"].get("ladder", {}).get("transient_strain", 0.0))
        out = []
        for prof in (run["data"].get("profile") or {}).values():
            if FRAME_VX not in prof:
                continue
            keep = np.asarray(prof[FRAME_STRAIN], dtype=float) >= transient
            vx = mean_profile(np.asarray(prof[FRAME_VX])[keep], np.asarray(prof[FRAME_COUNT])[keep])
            rate = float(prof["rate"])
            y = np.asarray(prof["y"], dtype=float)
            out.append({"rate": rate, "y": y, "vx": vx, "width": band_width(y, vx, rate),
                        "seed": run_seed})
        if out:
            return sorted(out, key=lambda p: -p["rate"])
    return []


def plot_rate_profiles(m: Measurement, profiles: Sequence[Mapping[str, Any]],
                       path: Path) -> Path:
    """``v_x(y) / (rate L_y)`` against ``y / L_y`` at every rate of one run, one panel.

    The drift is removed (each profile's mean is that of the imposed line), so a
    homogeneous flow lies on the imposed line ``v_x / (rate L_y) = y / L_y`` (dashed);
    the legend gives each rate with its sheared width
    (:func:`wetgran.analyse.banding.band_width`).
    """
    import matplotlib  # noqa: PLC0415  (colour map only)

    fig, (ax,) = _figure(1, width=6.0, height=4.6)
    ax.plot([0, 1], [0, 1], "--", color="0.3", lw=1.2, label="imposed shear")
    cmap = matplotlib.colormaps["viridis"]
    for i, prof in enumerate(profiles):
        y, vx, rate = np.asarray(prof["y"], float), np.asarray(prof["vx"], float), prof["rate"]
        ly = 2.0 * y.size * float(y[0])
        u = (vx - np.nanmean(vx - rate * y)) / (rate * ly)
        width = prof.get("width", math.nan)
        ax.plot(y / ly, u, "o-", ms=3.5, lw=1.2, color=cmap(i / max(len(profiles) - 1, 1)),
                label=f"γ̇ = {rate:g} /τ, width {width:.2f}" if math.isfinite(width)
                else f"γ̇ = {rate:g} /τ")
    ax.set_xlim(0, 1)
    ax.set_xlabel(r"$y / L_y$")
    ax.set_ylabel(r"$v_x / (\dot\gamma L_y)$ (drift removed)")
    seed = profiles[0].get("seed") if profiles else None
    ax.set_title("one run per rate" + (f" (seed {seed})" if seed is not None else ""),
                 fontsize="medium")
    ax.legend(fontsize="x-small")
    fig.suptitle(f"Velocity profiles per rate: {m.label}")
    return _save(fig, path)


def _above_onset(ax: Axes, groups: Mapping[float, Sequence[Measurement]], x: str,
                 scale: Callable[[Measurement], float], label: Callable[[float], str],
                 labelled: Sequence[float] = ()) -> int:
    """The yield stresses of the banded points fitted above their onset, ``sigma_y *
    scale(m)``: open markers in the colour of their group, dashed error bars.

    A group not in ``labelled`` (no point of it has a ``sigma_y``) is named by its
    series here.  Returns the number of points drawn.
    """
    drawn = 0
    for i, (value, group) in enumerate(groups.items()):
        marker, color = _style(i)
        sub = [m for m in group if math.isfinite(m.sigma_y_above_onset * scale(m))]
        for j, m in enumerate(sub):
            bars = ax.errorbar([getattr(m, x)], [m.sigma_y_above_onset * scale(m)],
                               yerr=[m.sigma_y_above_onset_err * scale(m)], fmt=marker,
                               color=color, ms=6, capsize=2.5, lw=1.0, mfc="white",
                               label=label(value) if j == 0 and value not in labelled else None)
            bars[0].set_gid(ABOVE_ONSET_GID)
            for line in bars[2]:
                line.set_linestyle("--")
        drawn += len(sub)
    if drawn:
        ax.plot([], [], "o", color="0.3", mfc="white", ls="none", label=ABOVE_ONSET_LABEL)
    return drawn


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
            sub = [m for m in group if is_flagged(m) == flagged]
            if sub:
                _errorbar(ax, [getattr(m, x) + shift for m in sub], [y(m) for m in sub],
                          [yerr(m) for m in sub], marker, color,
                          label=label(value) if not flagged or len(sub) == len(group) else None,
                          open_marker=flagged)
    if any(is_flagged(m) for g in groups.values() for m in g):
        ax.plot([], [], "o", color="0.3", mfc="white", ls="none", label="open: flagged")


def plot_sigma_phi(sc: Scaling, path: Path) -> Path:
    """``sigma_y(phi)`` per ``eps`` with the Eq. 6 fits (paper, Fig. 3 with inset)."""
    fig, (ax, ax_r) = _figure(2)
    ms = [m for g in sc.by_eps.values() for m in g]
    rcp = sc.scene.phi_rcp

    def eq6(m: Measurement) -> float:
        return eq6_or_nan(m.phi, rcp)

    _scatter_groups(ax, sc.by_eps, "phi", lambda m: m.sigma_y, lambda m: m.sigma_y_err,
                    lambda e: f"ε = {e:g}")
    finite = {e: [m for m in g if math.isfinite(eq6(m))] for e, g in sc.by_eps.items()}
    _scatter_groups(ax_r, finite, "phi", lambda m: m.sigma_y / eq6(m),
                    lambda m: m.sigma_y_err / eq6(m), lambda e: f"ε = {e:g}")
    shown = [e for e, g in sc.by_eps.items() if any(math.isfinite(m.sigma_y) for m in g)]
    _above_onset(ax, sc.by_eps, "phi", lambda m: 1.0, lambda e: f"ε = {e:g}", shown)
    _above_onset(ax_r, finite, "phi", lambda m: 1.0 / eq6(m), lambda e: f"ε = {e:g}", shown)
    phis = [m.phi for m in ms if math.isfinite(eq6(m))]
    if phis:
        lo, hi = max(0.01, min(phis) - 0.03), max(phis) + 0.6 * (rcp - max(phis))
        grid = np.linspace(lo, hi, 200)
        for i, eps in enumerate(sc.by_eps):
            k = sc.K.get(eps)
            if k is None:
                continue
            _, color = _style(i)
            ax.plot(grid, k.value * np.asarray(eq6_scaling(grid, rcp)), "-", color=color, lw=1.2,
                    label=f"Eq. 6, K = {format_pm(k.value, k.error)}")
            ax_r.axhline(k.value, color=color, lw=1.0)
            if math.isfinite(k.error):
                ax_r.axhspan(k.value - k.error, k.value + k.error, color=color, alpha=0.12, lw=0)
    ax.axvline(rcp, color="0.5", ls=":", lw=1.0, label=f"φ_rcp = {rcp:g}")
    ax.set_xlabel("packing fraction φ")
    ax.set_ylabel(rf"yield stress $\sigma_y$ {STRESS_UNIT}")
    ax.legend(fontsize="small")
    ax_r.set_xlabel("packing fraction φ")
    ax_r.set_ylabel(r"$\sigma_y\,[(\phi_{rcp}-\phi)/\phi]^{2/3}/\phi^2$ " + STRESS_UNIT)
    ax_r.set_title("Fig. 3 inset: constant if Eq. 6 holds", fontsize="medium")
    fig.suptitle(f"Yield stress against packing fraction: {_set_label('φ', [m.phi for m in ms])}"
                 f", {_set_label('ε', sc.by_eps)}, {_set_label('L', [m.length for m in ms])}")
    return _save(fig, path)


def plot_sigma_eps(sc: Scaling, path: Path) -> Path:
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
    # the banded points above their onset, also of a phi without a sigma_y (paper: 0.6)
    banded = {p: [m for m in g if m.eps > 0] for p, g in sc.by_phi.items()}
    shown = [p for p, g in groups.items() if g]
    _above_onset(ax, banded, "eps", lambda m: 1.0, label, shown)
    _above_onset(ax_r, banded, "eps", lambda m: 1.0 / math.sqrt(m.eps),
                 lambda p: f"φ = {p:g}", shown)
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


def plot_collapse(ms: Sequence[Measurement], sc: Scaling, path: Path) -> Path:
    """``sigma_y / (eps**(1/2) eq6_scaling(phi))`` of all measurements (paper, Fig. 5)."""
    fig, (ax,) = _figure(1, width=6.4, height=4.6)
    points = [m for m in ms if math.isfinite(m.eq7_basis)]
    groups = group_by(points, "eps")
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
# the phase diagram in the (phi, eps) plane
# --------------------------------------------------------------------------------------


def _has_number(m: Measurement) -> bool:
    return math.isfinite(m.sigma_y) and m.sigma_y > 0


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

REGIONS = {
    "yield stress": ("tab:green", "yield stress (σ_y measured)"),
    "banded": ("tab:purple", "shear banding (onset rate annotated)"),
    "no yield stress": ("tab:red", "no yield stress: fluid, or not measured"),
}
"""Colour and legend label of each region of :func:`plot_phase_map`."""


def point_region(m: Measurement) -> str:
    """The region of the phase map ``m`` belongs to: ``"banded"`` (flagged
    ``shear_banding``), ``"yield stress"`` (a positive ``sigma_y``) or
    ``"no yield stress"`` (no plateau, a failed run, or nothing measured)."""
    if SHEAR_BANDING in m.all_flags:
        return "banded"
    return "yield stress" if _has_number(m) else "no yield stress"


def _onset_text(m: Measurement) -> str:
    """``"onset 0.0182/τ"`` (and ``σ_y`` above it), or why there is none."""
    onset = (m.banding.onset_rate if m.banding is not None
             else m.above_onset.onset_rate if m.above_onset is not None else None)
    if onset is None:
        return "onset n/a" if m.banding is None else "no onset"
    text = f"onset {onset:g}/τ"
    if math.isfinite(m.sigma_y_above_onset):
        text += f"\nσ_y above: {m.sigma_y_above_onset:.2g}"
    return text


def _draw_regions(ax: Axes, points: Sequence[Measurement]) -> None:
    """Shade the plane by the region of the nearest point (in ``phi`` and ``log10 eps``,
    each scaled by its range) over the axes' extent, under everything else."""
    x = np.array([m.phi for m in points])
    y = np.log10([m.eps for m in points])
    sx, sy = (np.ptp(x) or 1.0), (np.ptp(y) or 1.0)
    (x0, x1), (y0, y1) = ax.get_xlim(), np.log10(ax.get_ylim())
    gx, gy = np.meshgrid(np.linspace(x0, x1, 240), np.linspace(y0, y1, 200))
    dist = ((gx[..., None] - x) / sx) ** 2 + ((gy[..., None] - y) / sy) ** 2
    names = list(REGIONS)
    cls = np.array([names.index(point_region(m)) for m in points])[np.argmin(dist, axis=-1)]
    ax.pcolormesh(gx, 10**gy, cls, cmap=ListedColormap([c for c, _ in REGIONS.values()]),
                  vmin=-0.5, vmax=len(names) - 0.5, alpha=0.18, shading="auto", zorder=0,
                  rasterized=True)


def plot_phase_map(ms: Sequence[Measurement], path: Path, phi_rcp: float = PHI_RCP) -> Path:
    """The jamming phase diagram: its regions and ``sigma_y`` over the ``(phi, eps)`` plane.

    The plane is shaded by three regions (:data:`REGIONS`, :func:`point_region`): a
    yield stress (``sigma_y`` measured), shear banding (each banded point annotated
    with its onset rate, and the ``sigma_y`` fitted above it where there is one) and
    no yield stress (fluid, or not measured), each place taking the region of the
    nearest measured point.  ``log10 sigma_y`` is interpolated linearly over a
    Delaunay triangulation of the points with a number in the ``(phi, log10 eps)``
    plane (no extrapolation beyond their hull; shear-banded points are left out) and
    drawn as filled contours with a logarithmic colour scale (values in the JSON
    export and the report table); every measured point is marked, those without a
    number or with flags distinctly, and ``phi_rcp`` (that of their scene, default the
    paper's 0.84) is drawn as a vertical line.
    """
    fig, (ax,) = _figure(1, width=6.4, height=5.8)
    points = [m for m in ms if m.eps > 0]
    phis = [m.phi for m in points]
    epss = [m.eps for m in points]
    ax.set_xlim(min(phis) - 0.02, max(max(phis), phi_rcp) + 0.02)
    ax.set_yscale("log")
    ax.set_ylim(min(epss) / 1.3, max(epss) * 1.3)
    _draw_regions(ax, points)
    good = [m for m in points if point_region(m) == "yield stress"]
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
    for m in points:
        if point_region(m) == "banded":
            # upright above the marker: the banded points of a row are one grid step
            # (0.04 in phi) apart, too close for the labels side by side
            ax.annotate(_onset_text(m), (m.phi, m.eps), xytext=(0, 8),
                        textcoords="offset points", ha="center", va="bottom",
                        rotation=90, fontsize=6, color="indigo", gid=ONSET_GID)
    ax.axvline(phi_rcp, color="0.3", ls=":", lw=1.2, label=f"φ_rcp = {phi_rcp:g} (jamming)")
    ax.set_xlabel("packing fraction φ")
    ax.set_ylabel(r"capillary bridge energy $\varepsilon$ [$F_c\,D$]")
    handles, labels = ax.get_legend_handles_labels()
    for color, label in REGIONS.values():
        handles.append(Patch(facecolor=color, alpha=0.35, edgecolor="none"))
        labels.append(f"region: {label}")
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize="x-small")
    fig.suptitle(f"Jamming phase diagram: σ_y over (φ, ε), {len(good)} of {len(points)} "
                 f"points with a number, {_set_label('L', [m.length for m in points])}",
                 fontsize="medium")
    return _save(fig, path)

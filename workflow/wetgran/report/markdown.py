"""The markdown text of the report (``report.md``).

The tables of the measurements, of the comparison with Eq. 7 and of the energy
balance, the phase-diagram fit, the software versions of the runs, the links to the
figures, the notes, and the fits of Eq. 7 with free exponents.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..analyse.balance import BALANCE_SIGMAS, BALANCE_TOLERANCE
from ..constants import PAPER_B, PAPER_B_ERR, PHI_RCP
from ..flags import SHEAR_BANDING
from ..phase_data import scaling_fits
from ..reduce.stress import COMPONENTS
from ..results.schema import Measurement, PhaseDiagram, RunInfo
from ..scene import PAPER_SCENE, Scene
from .common import Prefactor, Scaling, eq7_prediction, format_pm, is_flagged

__all__ = ["free_exponent_section", "markdown_text"]


def _num(value: float, spec: str = ".4g") -> str:
    return format(value, spec) if math.isfinite(value) else "n/a"


def _cell(text: str) -> str:
    """Escape a markdown table cell."""
    return text.replace("|", r"\|").replace("\n", " ")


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
        pred, pred_err = eq7_prediction(m.phi, m.eps, phi_rcp=m.scene.phi_rcp)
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


def _banding_rows(ms: Sequence[Measurement]) -> list[list[str]]:
    rows = []
    for m in ms:
        if SHEAR_BANDING not in m.all_flags:
            continue
        b, above = m.banding, m.above_onset
        onset = (b.onset_rate if b is not None
                 else above.onset_rate if above is not None else None)
        if b is None:
            seeds = width = "n/a"
            rule = "not stored"
        else:
            rule = b.rule.split(":")[0]
            k = b.rates.index(onset) if onset in b.rates else None
            seeds = "—" if k is None else f"{b.seeds_banded[k]} of {b.seeds_tested[k]}"
            width = "—" if k is None else format_pm(b.width[k], b.width_err[k])
        if above is None:
            sigma, used = "n/a", "n/a"
        else:
            sigma = format_pm(m.sigma_y_above_onset, m.sigma_y_above_onset_err)
            used = ", ".join(f"{r:g}" for r in above.rates) or "none"
            if not math.isfinite(m.sigma_y_above_onset):
                sigma = "none (fewer than 3 rates above the onset, or no plateau)"
        rows.append([m.key, f"{m.phi:g}", f"{m.eps:g}", rule,
                     "n/a" if onset is None else f"{onset:g}", seeds, width, used, sigma])
    return rows


def _banding_lines(ms: Sequence[Measurement]) -> list[str]:
    rows = _banding_rows(ms)
    if not rows:
        return ["No point is flagged `shear_banding`."]
    lines = [f"{len(rows)} point(s) flagged `shear_banding` (no σ_y: the yield stress of a "
             "banded packing depends on its history). Onset: the highest rate at which the "
             "point bands (binomial rule over its seeds); width: the fraction of the box "
             "carrying 80 % of the velocity jump at the onset, over 0.8 (1: the whole gap "
             "shears), mean over the seeds; σ_y above the onset: Eq. 2 of the offsets fitted "
             "on the faster rates only (open markers in Figs. 3 and 4, not in any fit). "
             "n/a: the point was stored before the per-frame profiles and their verdict.", ""]
    lines += _table(["key", "φ", "ε", "rule", "onset rate", "seeds banded at onset",
                     "width at onset", "rates above onset", "σ_y above onset"], rows)
    return lines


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


def _prefactor_text(p: Prefactor | None, phi_rcp: float) -> str:
    if p is None:
        return (f"n/a (no measurement with 0 < φ < {phi_rcp:g}, ε > 0 and a positive σ_y "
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
                         f"{m.scene.phi_rcp:g} and ε > 0); left out of the scaling fits and "
                         "Fig. 5.")
        elif not m.has_error:
            notes.append(f"{m.key}: σ_y has no positive error; left out of the scaling fits.")
        missing = [r for r in m.run_ids if r not in stored]
        if missing:
            notes.append(f"{m.key}: {len(missing)} of its {len(m.run_ids)} runs are not in the "
                         f"file ({', '.join(missing[:5])}{', …' if len(missing) > 5 else ''}).")
    if any(is_flagged(m) for m in ms):
        notes.append("Flagged measurements are drawn with open symbols in Figs. 3–5 and are "
                     "included in the fits made here.")
    return notes


def markdown_text(source: Path, ms: Sequence[Measurement], pd: PhaseDiagram | None,
                  sc: Scaling, runs: Sequence[RunInfo], figures: Sequence[Path],
                  outdir: Path) -> str:
    """The markdown of the report, up to (without) the fits with free exponents.

    Parameters
    ----------
    source : Path
        The results file or ``.json`` export the report is made of.
    ms : sequence of Measurement
        Its measurements.
    pd : PhaseDiagram or None
        Its stored phase-diagram fit, if any.
    sc : Scaling
        The phase-diagram analysis of ``ms`` (:func:`wetgran.report.common.scaling`).
    runs : sequence of RunInfo
        Its runs.
    figures : sequence of Path
        The figures made, linked in their order.
    outdir : Path
        The output directory; the links are relative to it.

    Returns
    -------
    str
        The text, ending with a newline.
    """
    rcp = sc.scene.phi_rcp
    lines = [f"# wetgran report: {source.name}", "",
             f"Source: `{source}` — {len(ms)} measurement(s), {len(runs)} run(s). "
             "Stresses in F_c/D, shear rates in τ⁻¹.", ""]
    if sc.scene != PAPER_SCENE:
        lines += [f"Scene: {sc.scene.label} (the paper's: dimension 2, friction 0, "
                  f"restitution 1); Eqs. 6 and 7 with φ_rcp = {rcp:g}. The paper's B and "
                  "exponents are those of its frictionless disks.", ""]
    lines += ["## Measurements", ""]
    lines += _table(["key", "φ", "ε", "L", "seeds", "σ_y", "σ₁", "σ₂", "S_xx(0)", "S_yy(0)",
                     "S_xy(0)", "model (xx / yy / xy)", "flags"], _measurement_rows(ms))
    lines += ["", "σ_y: von Mises yield stress (Eq. 2) of the offsets; σ₁ ≥ σ₂: principal "
              "stresses (Eq. 1); S(0): offsets extrapolated to γ̇ → 0 with the model given.",
              "", "## Shear banding", "", *_banding_lines(ms),
              "", "## Comparison with Eq. 7", "",
              f"Eq. 7: σ_y ≃ B ε^(1/2) (φ/(φ_rcp − φ))^(2/3) φ² with φ_rcp = {rcp:g} and the "
              f"paper's B = {format_pm(PAPER_B, PAPER_B_ERR)}. Δ = σ_y − prediction; "
              "Δ/err(σ_y) uses the measurement's standard error alone, Δ/err(total) = "
              "Δ/√(err(σ_y)² + err(prediction)²) also the paper's uncertainty of B; "
              "B_meas = σ_y/(ε^(1/2) (φ/(φ_rcp − φ))^(2/3) φ²).", ""]
    lines += _table(["key", "φ", "ε", "L", "σ_y", f"Eq. 7 (B = {PAPER_B:g} ± {PAPER_B_ERR:g})",
                     "σ_y / Eq. 7", "Δ/err(σ_y)", "Δ/err(total)", "B_meas"], _eq7_rows(ms))
    lines += [""]
    b = sc.B
    lines.append(f"- B used in Fig. 5: {_prefactor_text(b, rcp)}")
    if b is not None:
        z = (b.value - PAPER_B) / math.hypot(b.error if math.isfinite(b.error) else 0.0,
                                             PAPER_B_ERR)
        lines.append(f"- deviation from the paper: (B − {PAPER_B:g})/√(err(B)² + "
                     f"{PAPER_B_ERR:g}²) = {_num(z, '+.2f')}")
    if pd is not None and sc.B_refit is not None:
        lines.append(f"- B refitted here from the measurements: "
                     f"{_prefactor_text(sc.B_refit, rcp)}")
    lines += ["", "## Energy balance", ""]
    lines += _energy_lines(ms)
    lines += ["", "## Phase diagram", ""]
    if pd is None:
        lines.append("No `/phase_diagram` group in the file (written by 'wetgran sweep'); the "
                     "prefactors below are fitted here with wetgran.fitting.")
    elif pd.phi_rcp != rcp:
        lines.append(f"The `/phase_diagram` group was fitted with φ_rcp = {pd.phi_rcp:g}, not "
                     f"this scene's {rcp:g}: it is not used; the prefactors below are fitted "
                     "here.")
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


def free_exponent_section(ms: Sequence[Measurement], scene: Scene = PAPER_SCENE) -> str:
    """Markdown: B of Eq. 7 and the fits of Eq. 7 with free exponents (and free phi_rcp),
    with the ``phi_rcp`` of ``scene``, the scene of ``ms``."""
    fits = scaling_fits([{"key": m.key, "phi": m.phi, "eps": m.eps, "sigma_y": m.sigma_y,
                          "sigma_y_err": m.sigma_y_err, "flags": list(m.all_flags)}
                         for m in ms], scene.phi_rcp)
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
                     cell("phi_rcp") if "phi_rcp" in params else f"{scene.phi_rcp:g} (fixed)",
                     f"{_num(fit['chi2'], '.2f')} / {fit['dof']}", _num(fit["error_scale"], ".2f"),
                     z("eps_exponent", 0.5), z("phi_exponent", 2.0 / 3.0),
                     f"{len(fit['points'])} points"])
    lines += _table(["fit", "B", "a", "b", "φ_rcp", "χ²/dof", "scale", "z(a)", "z(b)", "note"],
                    rows)
    return "\n".join(lines) + "\n"

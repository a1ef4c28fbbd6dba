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
    per ``eps`` with the Eq. 6 fit, and ``sigma_y / eq6_scaling(phi)``; the yield
    stress of a banded point fitted above its onset as an open marker with dashed
    error bars ("above the banding onset"; not in the fits);
``fig4_sigma_eps.png``
    if at least two measurements share ``phi`` at different ``eps``: ``sigma_y(eps)``
    per ``phi`` (log--log) with the ``eps**(1/2)`` line, and ``sigma_y / eps**(1/2)``;
    the values above the banding onset as in Fig. 3, also of a ``phi`` without any
    ``sigma_y`` (the paper's ``phi = 0.6`` series is drawn when it was measured,
    even where it bands);
``fig5_collapse.png``
    if there are at least two measurements: ``sigma_y / (eps**(1/2) eq6_scaling(phi))``
    with ``B`` (``/phase_diagram``, else :func:`wetgran.reduce.scaling.fit_eq7`) and the
    paper's ``B = 9.1 +- 1.1``;
``fig_phase_diagram.png``
    if the measurements span at least two ``phi`` and two ``eps > 0``: the jamming
    phase diagram in the ``(phi, eps)`` plane, shaded by its three regions (a yield
    stress, shear banding with each point's onset rate, no yield stress), ``sigma_y``
    as colour (log scale) and contours interpolated on the measured grid, the measured
    points marked and the points without a number or with flags drawn distinctly
    (:func:`plot_phase_map`);
``fig_rate_profiles_<key>.png``
    with ``profiles`` (``--profiles FILE.h5``): per measurement of that results file
    with per-frame velocity profiles, one run's time-averaged ``v_x(y) / (rate L_y)``
    against ``y / L_y`` at every rate, the imposed line dashed (:func:`plot_rate_profiles`);
``report.md``
    the table of all measurements, the shear-banded points with their onsets and the
    yield stress above them, the comparison with Eq. 7 for ``B = 9.1``, the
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

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..constants import PAPER_B, PAPER_B_ERR
from ..phase_data import load_phase_json
from ..results.read import load_measurements, read_results
from ..results.schema import (
    MODEL_ALIASES,
    PHASE_DIAGRAM,
    ComponentFit,
    Measurement,
    PhaseDiagram,
    RunInfo,
)
from ..scene import one_scene
from ..storage import ResultsFile
from .common import Prefactor, eq7_prediction, format_pm, scaling
from .figures import (
    DPI,
    plot_collapse,
    plot_energy_balance,
    plot_fig1,
    plot_fig2,
    plot_ladder,
    plot_phase_map,
    plot_profiles,
    plot_rate_profiles,
    plot_sigma_eps,
    plot_sigma_phi,
    principal_path,
    read_profiles,
    read_rate_profiles,
)
from .figures import von_mises_ellipse as von_mises_ellipse  # kept at wetgran.report
from .markdown import free_exponent_section, markdown_text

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
    "plot_rate_profiles",
    "principal_path",
    "read_rate_profiles",
]


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", key).strip("_") or "measurement"


def _spans_phase_plane(ms: Sequence[Measurement]) -> bool:
    """At least two ``phi`` and two ``eps > 0``: a plane to draw."""
    return len({m.phi for m in ms}) >= 2 and len({m.eps for m in ms if m.eps > 0}) >= 2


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


def make_report(path: str | Path, outdir: str | Path,
                profiles: str | Path | None = None) -> ReportResult:
    """Write the figures (paper, Figs. 2--5) and ``report.md`` of a results file.

    Parameters
    ----------
    path
        Results file written by :class:`wetgran.storage.ResultsFile`, or a ``.json``
        phase-diagram document written by :func:`wetgran.phase_data.export_phase_diagram`.
    outdir
        Output directory (created if missing; existing figures are overwritten).
    profiles
        A results file whose runs stored per-frame velocity profiles (e.g. of a point
        at the banding boundary): per measurement of it, the profiles of one run at
        every rate (``fig_rate_profiles_<key>.png``).  None: no such figure.

    Returns
    -------
    ReportResult

    Raises
    ------
    ResultsFileError
        If the file is missing, not a wetgran results file, or a measurement lacks a
        required entry.
    ValueError
        If the file has no measurements, or measurements of more than one scene
        (:func:`wetgran.scene.one_scene`: a report is of one scene, with its
        ``phi_rcp``).
    """
    source, ms, pd, runs = _read_source(path)
    one_scene((m.key for m in ms), f"'{path}'",
              "export each scene to a document of its own ('wetgran export FILE --scene "
              "NAME --out NAME.json') and report that")
    sc = scaling(ms, pd)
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
        slowest = read_profiles(rf, m) if rf is not None else []
        if slowest:
            figures.append(plot_profiles(m, slowest, out / f"fig_profile_{slug}.png"))
    if sc.by_eps:
        figures.append(plot_sigma_phi(sc, out / "fig3_sigma_phi.png"))
    if sc.by_phi:
        figures.append(plot_sigma_eps(sc, out / "fig4_sigma_eps.png"))
    if len(ms) >= 2:
        figures.append(plot_collapse(ms, sc, out / "fig5_collapse.png"))
    if _spans_phase_plane(ms):
        figures.append(plot_phase_map(ms, out / "fig_phase_diagram.png", sc.scene.phi_rcp))
    if profiles is not None:
        rp = ResultsFile(profiles)
        for m in load_measurements(profiles):
            per_rate = read_rate_profiles(rp, m)
            if per_rate:
                figures.append(plot_rate_profiles(
                    m, per_rate, out / f"fig_rate_profiles_{_slug(m.key)}.png"))
    markdown = out / "report.md"
    markdown.write_text(markdown_text(source, ms, pd, sc, runs, figures, out)
                        + free_exponent_section(ms, sc.scene), encoding="utf-8")
    return ReportResult(figures, markdown)

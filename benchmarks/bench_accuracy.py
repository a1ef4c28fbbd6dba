"""Accuracy of sigma_y against its cost: every knob of a measurement varied alone.

A reduced study that fits the shared 2 cores (about 40 CPU minutes): the base
setting is phi = 0.8, eps = 0.01, L = 10 (N = 102), 4 seeds, the quick ladder,
velocity Verlet at dt = 0.001, C = 300, n = 1/2.  Each setting of :func:`settings`
changes one knob of the base; the reference is the best affordable setting
(dt = 0.0005, 16 seeds).  For each setting the script records sigma_y with its
statistical error, the energy balance per rate, and the CPU seconds of its LAMMPS
runs (``time.process_time`` of the worker, packing included, stored with every
run as ``cpu_time``).  For the time-step knob it also records the NVE error per
particle per tau (``bench_timestep.one``, L = 14, 20 tau).  The ``lead`` settings
check the falling energy balance at the slow rates of the standard ladder
(L = 10, 2 seeds instead of L = 20, 6 seeds).

``--scene`` runs the same study for other grains (:data:`STUDIES`), each with its own
base, reference, settings and files (``_3d``, ``_mu0.5`` appended to the names
below): ``3d``, frictionless spheres at phi = 0.58, eps = 0.05, L = 6; ``mu0.5``,
disks with Coulomb friction mu = 0.5 (granular contacts, ``fix nve/sphere``) at the
state point of the disks.  Their settings have no NVE check (``bench_timestep.one``
runs frictionless disks); the energy balance per rate, which counts the measured
friction and damping dissipation, judges the integration.

    nice -n 15 .venv/bin/python benchmarks/bench_accuracy.py [--jobs 2] [--only NAME ...]
    .venv/bin/python benchmarks/bench_accuracy.py --report      # tables only, no runs
    nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene 3d --jobs 1

Resumable: every run is stored in ``benchmarks/accuracy_runs.h5`` (not in git)
the moment it finishes, and every finished setting in
``benchmarks/results/bench_accuracy.json`` (with the machine, versions and commit);
a rerun skips both.  Writes the generated tables to
``benchmarks/results/bench_accuracy.md`` and the figure
``docs/figures/accuracy_pareto.png`` from the JSON; the curated page that cites
them is ``docs/validation/accuracy.md`` (``docs/validation/accuracy_scenes.md`` for the
other scenes), which a rerun does not touch.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench_pair import RESULTS as RESULTS_DIR
from bench_pair import machine
from bench_timestep import one as nve_error

from wetgran.measure import StatePoint, measure
from wetgran.params import (
    IntegrationParams,
    LadderParams,
    ModelParams,
    geometric_rates,
    granular_contact,
    n_particles,
    preset,
)
from wetgran.scene import PAPER_SCENE, Scene
from wetgran.storage import ResultsFile
from wetgran.versions import versions

HERE = Path(__file__).resolve().parent
FIGURES = HERE.parent / "docs" / "figures"

PHI, EPS = 0.8, 0.01
BASE_SEEDS = (1, 2, 3, 4)
QUICK = preset("quick")
REFERENCE = "reference"
TARGETS = (0.10, 0.05, 0.02)


@dataclass(frozen=True)
class Study:
    """The study of one scene: its grains, state point, base box and files.

    Attributes
    ----------
    scene : wetgran.scene.Scene
        The grains; its :attr:`~wetgran.scene.Scene.name` is the ``--scene`` value
        (``2d``, ``3d``, ``mu0.5``) and its :attr:`~wetgran.scene.Scene.suffix` ends the
        study's file names (none for the paper's disks).
    phi, eps : float
        The state point.
    length : float
        Box length of the base setting.
    grains : str
        What the grains are, for the tables (empty for the paper's disks).
    key : str
        The ``--scene`` name of a second study of the same grains at another state
        point (empty: the scene's own name); it also ends the file names.
    """

    scene: Scene
    phi: float
    eps: float
    length: float
    grains: str = ""
    key: str = ""

    @property
    def name(self) -> str:
        """The ``--scene`` name."""
        return self.key or self.scene.name

    @property
    def suffix(self) -> str:
        """What ends the study's file names (none for the paper's disks)."""
        return f"_{self.key}" if self.key else self.scene.suffix

    @property
    def results(self) -> Path:
        """The finished settings (JSON)."""
        return RESULTS_DIR / f"bench_accuracy{self.suffix}.json"

    @property
    def runs(self) -> Path:
        """The results file of the runs (not in git)."""
        return HERE / f"accuracy_runs{self.suffix}.h5"

    @property
    def doc(self) -> Path:
        """The generated tables (not a docs page: ``docs/validation/accuracy.md`` cites
        them)."""
        return RESULTS_DIR / f"bench_accuracy{self.suffix}.md"

    @property
    def figure(self) -> Path:
        """The Pareto figure."""
        return FIGURES / f"accuracy_pareto{self.suffix}.png"

    @property
    def page(self) -> str:
        """The curated docs page that cites the tables."""
        return ("docs/validation/accuracy.md" if self.scene == PAPER_SCENE
                else "docs/validation/accuracy_scenes.md")

    @property
    def command(self) -> str:
        """The command that runs the study."""
        if self.scene == PAPER_SCENE:
            return "nice -n 15 .venv/bin/python benchmarks/bench_accuracy.py"
        return f"nice -n 10 .venv/bin/python benchmarks/bench_accuracy.py --scene {self.name}"

    @property
    def nve_check(self) -> bool:
        """Whether the settings carry the NVE error of ``bench_timestep.one`` (the paper's
        frictionless disks only)."""
        return self.scene == PAPER_SCENE

    def model(self, s: Setting) -> ModelParams:
        """The model of the runs of setting ``s``."""
        return ModelParams(C=s.C, exponent=s.exponent, eps=self.eps,
                           dimension=self.scene.dimension, friction=self.scene.friction,
                           restitution=self.scene.restitution)

    def n_particles(self, length: float) -> int:
        """Number of grains in a box of side ``length``."""
        return n_particles(self.phi, length, dimension=self.scene.dimension)

    def describe(self) -> dict[str, Any]:
        """JSON-compatible description of the study."""
        return {"name": self.name, "phi": self.phi, "eps": self.eps, "length": self.length,
                "dimension": self.scene.dimension, "friction": self.scene.friction,
                "grains": self.grains}


def _ladder(**changes: Any) -> LadderParams:
    """The quick ladder with some fields changed."""
    base = {**QUICK.to_dict(), "strain_per_rate": QUICK.strain_per_rate[0]}
    return LadderParams(**{**base, **changes})


@dataclass(frozen=True)
class Setting:
    """One measurement setting: the base with one knob changed.

    Attributes
    ----------
    name : str
        Unique key in the results JSON.
    knob : str
        The knob varied (``dt``, ``C``, ``n``, ``L``, ``ladder``, ``seeds``, ``lead``).
    label : str
        Short description of the value of the knob.
    """

    name: str
    knob: str = ""
    label: str = ""
    length: float = 10.0
    seeds: tuple[int, ...] = BASE_SEEDS
    C: float = 300.0
    exponent: float = 0.5
    integrator: str = "verlet"
    dt: float = 1e-3
    ladder: LadderParams = field(default_factory=lambda: QUICK)
    dt_rate: float = 0.0
    dt_exponent: float = 0.5

    @property
    def integration(self) -> IntegrationParams:
        """The integration section of the setting's runs."""
        return IntegrationParams(integrator=self.integrator, dt=self.dt, dt_rate=self.dt_rate,
                                 dt_exponent=self.dt_exponent)

    def describe(self) -> dict[str, Any]:
        """JSON-compatible parameters of the setting."""
        d = asdict(self)
        d["ladder"] = self.ladder.to_dict()
        d["seeds"] = list(self.seeds)
        return d


def _dt_for_C(C: float) -> float:
    """Time step with the stability margin of C = 300 at dt = 0.001.

    For n = 1/2 the contact time of a collision scales as C^(-1/(n+1)) = C^(-2/3),
    and so does the time step of the same margin; rounded to 3 digits.
    """
    return float(f"{1e-3 * (C / 300.0) ** (-2.0 / 3.0):.3g}")


C_HERTZ = 1.3e6
"""C for n = 3/2 with the contact stiffness dF/d(delta) of n = 1/2, C = 300 at F = Fc.

dF/d(delta) = n C_ij^(1/n) F^((n-1)/n) with C_ij = C sqrt(R_eff) (Eq. 3b); equal
stiffness at F = Fc for the mean R_eff = 1/4 of the mixture gives
C' = C^3 R_eff / 3^(3/2) = 1.3e6."""

LEAD_LADDER = preset("standard")
"""The measured lead: the standard ladder (8 rates 0.05 -> 0.001, strain 5), reduced
to L = 10 and 2 seeds."""


def _settings_2d() -> list[Setting]:
    """The settings of the paper's disks."""
    lead = {"knob": "lead", "seeds": (1, 2), "ladder": LEAD_LADDER}
    return [
        Setting("base", "base", "base: Verlet dt 1e-3, C 300, n 1/2, L 10, 4 seeds, quick"),
        Setting(REFERENCE, "reference", "reference: Verlet dt 5e-4, 16 seeds",
                seeds=tuple(range(1, 17)), dt=5e-4),
        Setting("verlet_dt2e-3", "dt", "Verlet dt 2e-3", dt=2e-3),
        Setting("verlet_dt5e-4", "dt", "Verlet dt 5e-4", dt=5e-4),
        Setting("gear_dt2e-3", "dt", "Gear dt 2e-3", integrator="gear", dt=2e-3),
        Setting("gear_dt1e-3", "dt", "Gear dt 1e-3", integrator="gear", dt=1e-3),
        Setting("lead_verlet_dt1e-3", label="standard ladder, Verlet dt 1e-3", **lead),
        Setting("lead_verlet_dtscaled", label="standard ladder, Verlet dt 1e-3 "
                "x (rate/0.005)^(1/2) below 0.005", dt_rate=0.005, **lead),
        Setting("verlet_dtscaled", "dt", "Verlet dt 1e-3 x (rate/0.01)^(1/2) below 0.01",
                dt_rate=0.01),
        Setting("seeds2", "seeds", "2 seeds", seeds=(1, 2)),
        Setting("seeds8", "seeds", "8 seeds", seeds=tuple(range(1, 9))),
        Setting("C100", "C", f"C 100, dt {_dt_for_C(100):g}", C=100.0, dt=_dt_for_C(100)),
        Setting("C1000", "C", f"C 1000, dt {_dt_for_C(1000):g}", C=1000.0,
                dt=_dt_for_C(1000)),
        Setting("n1.5", "n", f"n 3/2, C {C_HERTZ:g}", exponent=1.5, C=C_HERTZ),
        Setting("n1.5_C1000", "n", "n 3/2, C 1000 (softer)", exponent=1.5, C=1000.0),
        Setting("L14", "L", "L 14", length=14.0),
        Setting("ladder_5rates", "ladder", "lowest rate 0.00662 (5 rates)",
                ladder=_ladder(rates=QUICK.rates[:5])),
        Setting("ladder_7rates", "ladder", "lowest rate 0.0024 (7 rates)",
                ladder=_ladder(rates=(*QUICK.rates, 0.0024))),
        Setting("ladder_4rates", "ladder", "4 rates 0.05 -> 0.004",
                ladder=_ladder(rates=geometric_rates(0.05, 0.004, 4))),
        Setting("ladder_strain1", "ladder", "strain 1 per rate",
                ladder=_ladder(strain_per_rate=1.0, transient_strain=0.25)),
        Setting("ladder_strain4", "ladder", "strain 4 per rate",
                ladder=_ladder(strain_per_rate=4.0)),
        Setting("ladder_transient0.25", "ladder", "transient 0.25 (of 2)",
                ladder=_ladder(transient_strain=0.25)),
        Setting("ladder_transient1", "ladder", "transient 1.0 (of 2)",
                ladder=_ladder(transient_strain=1.0)),
        Setting("L20", "L", "L 20", length=20.0),
        Setting("lead_gear_dt1e-3", label="standard ladder, Gear dt 1e-3", integrator="gear",
                **lead),
        Setting("lead_verlet_dt5e-4", label="standard ladder, Verlet dt 5e-4", dt=5e-4,
                **lead),
        Setting("C3000", "C", f"C 3000, dt {_dt_for_C(3000):g}", C=3000.0,
                dt=_dt_for_C(3000)),
        Setting("gear_dt5e-4", "dt", "Gear dt 5e-4", integrator="gear", dt=5e-4),
    ]


def _settings_3d() -> list[Setting]:
    """The settings of the frictionless spheres (base L = 6).

    The reference is Gear at dt = 0.0005 with 8 seeds: Verlet at dt = 0.0005 with 8
    seeds (``verlet_dt5e-4_seeds8``) has no plateau in S_xx and S_zz on the quick
    ladder, so no sigma_y.  ``gear_dt5e-4``, ``verlet_dt5e-4`` and ``seeds2`` reuse the
    runs of these and of the base.
    """
    box = {"length": 6.0}
    return [
        Setting("base", "base", "base: Verlet dt 1e-3, C 300, n 1/2, L 6, 4 seeds, quick",
                **box),
        Setting("verlet_dt5e-4_seeds8", "dt", "Verlet dt 5e-4, 8 seeds",
                seeds=tuple(range(1, 9)), dt=5e-4, **box),
        Setting(REFERENCE, "reference", "reference: Gear dt 5e-4, 8 seeds",
                seeds=tuple(range(1, 9)), integrator="gear", dt=5e-4, **box),
        Setting("verlet_dt5e-4", "dt", "Verlet dt 5e-4", dt=5e-4, **box),
        Setting("gear_dt5e-4", "dt", "Gear dt 5e-4", integrator="gear", dt=5e-4, **box),
        Setting("seeds2", "seeds", "2 seeds", seeds=(1, 2), **box),
        Setting("verlet_dt2e-3", "dt", "Verlet dt 2e-3", dt=2e-3, **box),
        Setting("gear_dt1e-3", "dt", "Gear dt 1e-3", integrator="gear", dt=1e-3, **box),
        Setting("C100", "C", f"C 100, dt {_dt_for_C(100):g}", C=100.0, dt=_dt_for_C(100),
                **box),
        Setting("seeds8", "seeds", "8 seeds", seeds=tuple(range(1, 9)), **box),
        Setting("L8", "L", "L 8", length=8.0),
        Setting("C1000", "C", f"C 1000, dt {_dt_for_C(1000):g}", C=1000.0,
                dt=_dt_for_C(1000), **box),
    ]


MU_REFERENCE_SEEDS = tuple(range(1, 7))
"""The seeds of the reference of the frictional disks."""


def _settings_mu() -> list[Setting]:
    """The settings of the frictional disks (Verlet only: Gear has no rotations).

    The C knob changes the Hertz stiffness k_n of the granular contacts with it (matched
    to Eq. 3 at Fc, :func:`wetgran.params.granular_contact`).
    """
    return [
        Setting("base", "base", "base: Verlet dt 1e-3, C 300, L 10, 4 seeds, quick"),
        Setting(REFERENCE, "reference",
                f"reference: Verlet dt 5e-4, {len(MU_REFERENCE_SEEDS)} seeds",
                seeds=MU_REFERENCE_SEEDS, dt=5e-4),
        Setting("verlet_dt5e-4", "dt", "Verlet dt 5e-4", dt=5e-4),
        Setting("seeds2", "seeds", "2 seeds", seeds=(1, 2)),
        Setting("verlet_dt2e-3", "dt", "Verlet dt 2e-3", dt=2e-3),
        Setting("C100", "C", f"C 100, dt {_dt_for_C(100):g}", C=100.0, dt=_dt_for_C(100)),
        Setting("seeds8", "seeds", "8 seeds", seeds=tuple(range(1, 9))),
        Setting("L14", "L", "L 14", length=14.0),
        Setting("C1000", "C", f"C 1000, dt {_dt_for_C(1000):g}", C=1000.0,
                dt=_dt_for_C(1000)),
    ]


STUDIES = {
    "2d": Study(PAPER_SCENE, PHI, EPS, 10.0),
    "3d": Study(Scene(dimension=3), 0.58, 0.05, 6.0, grains="frictionless spheres"),
    "mu0.5": Study(Scene(friction=0.5), PHI, EPS, 10.0,
                   grains="disks with Coulomb friction mu = 0.5"),
    "3d_phi0.62": Study(Scene(dimension=3), 0.62, 0.05, 6.0,
                        grains="frictionless spheres", key="3d_phi0.62"),
    "mu0.1": Study(Scene(friction=0.1), 0.74, EPS, 10.0,
                   grains="disks with Coulomb friction mu = 0.1"),
}
"""The studies, by ``--scene`` name: ``3d`` sits at the spheres' banding boundary and
``mu0.5`` above the frictional disks' jamming; ``3d_phi0.62`` and ``mu0.1`` are the
same grains (mu 0.1 for mu 0.5) at a point away from both."""

_SETTINGS = {"2d": _settings_2d, "3d": _settings_3d, "mu0.5": _settings_mu,
             "3d_phi0.62": _settings_3d, "mu0.1": _settings_mu}


def settings(scene: str = "2d") -> list[Setting]:
    """All settings of ``scene``, most informative first (a partial study is still useful)."""
    s = _SETTINGS[scene]()
    names = [x.name for x in s]
    assert len(names) == len(set(names)), "setting names must be unique"
    return s


# ------------------------------------------------------------------ running


def _write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` atomically (temporary file in the same directory, then replace)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1, allow_nan=True)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_results(study: Study = STUDIES["2d"]) -> dict[str, Any]:
    """The finished settings of ``study`` (empty if none)."""
    if study.results.exists():
        return json.loads(study.results.read_text())
    return {"settings": {}}


def run_setting(s: Setting, jobs: int, study: Study = STUDIES["2d"]) -> dict[str, Any]:
    """Measure one setting; its runs go to (or come from) the study's runs file."""
    start = time.perf_counter()
    m = measure(StatePoint(study.phi, study.eps, s.length), study.runs, seeds=s.seeds,
                ladder=s.ladder, model=study.model(s), integration=s.integration,
                jobs=jobs, dump_frames=0)
    rf = ResultsFile(study.runs)
    runs = [rf.read_run(rid)["data"] for rid in m.run_ids]
    ys = m.yield_stress
    out: dict[str, Any] = {
        "setting": s.describe(),
        "sigma_y": ys.sigma_y, "sigma_y_err": ys.sigma_y_err,
        "cpu_s": float(sum(r["cpu_time"] for r in runs)),
        "cpu_per_run_s": [float(r["cpu_time"]) for r in runs],
        "n_atoms": int(runs[0]["n_atoms"]),
        "flags": list(m.flags),
        "rates": [float(r) for r in m.rates],
        "balance": [b.ratio for b in m.energy_balance],
        "balance_err": [b.error for b in m.energy_balance],
        "shear_power_per_particle": shear_power(m, s, study),
        "run_ids": list(m.run_ids),
        "wall_s_this_call": time.perf_counter() - start,
    }
    if study.nve_check and (s.knob in ("dt", "base", "reference", "C", "n")
                            or s.name.startswith("lead_")):
        with tempfile.TemporaryDirectory() as tmp:
            cpu0 = time.process_time()
            try:
                # at the time step of the slowest rate (differs from dt with dt_rate)
                dt = s.integration.dt_at(s.ladder.rates[-1])
                row = nve_error(s.exponent, s.C, dt, Path(tmp), integrator=s.integrator)
                out["nve_error"] = row["drift_per_particle_tau"]
            except Exception as exc:  # a blown-up run is a result
                out["nve_error"] = float("nan")
                out["nve_failure"] = str(exc).splitlines()[0]
            out["nve_cpu_s"] = time.process_time() - cpu0
    return out


def _failed(s: Setting, exc: BaseException) -> dict[str, Any]:
    """The record of a setting whose runs failed (e.g. lost atoms): no sigma_y, no cost."""
    msg = next((line for line in str(exc).splitlines() if "ERROR" in line),
               str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    nan = float("nan")
    return {"setting": s.describe(), "sigma_y": nan, "sigma_y_err": nan, "cpu_s": nan,
            "cpu_per_run_s": [], "run_ids": [], "n_atoms": 0, "flags": ["failed"],
            "failure": msg, "rates": [], "balance": [], "balance_err": [],
            "shear_power_per_particle": []}


def shear_power(m: Any, s: Setting, study: Study) -> list[float]:
    """Power put in by the shear per particle, -rate V <S_xy> / N, at each rate (V the
    area of the disks, the volume of the spheres)."""
    n = study.n_particles(s.length)
    volume = s.length**study.scene.dimension
    sxy = m.curves["Sxy"][0]
    return [float(-r * volume * v / n) for r, v in zip(m.rates, sxy, strict=True)]


# ------------------------------------------------------------------ analysis


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def errors_against(ref: dict[str, Any], res: dict[str, Any]) -> dict[str, float]:
    """Relative sigma_y error of a setting against the reference.

    ``bias`` = (sigma_y - sigma_ref) / sigma_ref with its own noise ``bias_err`` =
    sqrt(err^2 + err_ref^2) / sigma_ref; ``stat`` = err / sigma_ref, the statistical
    error of one measurement with the setting; ``total`` = sqrt(bias^2 + stat^2), the
    root-mean-square error of such a measurement (mean squared error = squared bias
    plus variance).
    """
    s0, e0 = ref["sigma_y"], ref["sigma_y_err"]
    s, e = res["sigma_y"], res["sigma_y_err"]
    if not (_finite(s) and _finite(e) and _finite(s0) and s0 != 0):
        nan = float("nan")
        return {"bias": nan, "bias_err": nan, "stat": nan, "total": nan}
    same = res["setting"]["name"] == ref["setting"]["name"]
    bias = 0.0 if same else (s - s0) / s0
    bias_err = 0.0 if same else math.hypot(e, e0) / s0
    stat = e / s0
    return {"bias": bias, "bias_err": bias_err, "stat": stat, "total": math.hypot(bias, stat)}


def pareto(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points on the lower-left front (no other point cheaper and better).

    Parameters
    ----------
    points
        ``(cost, error)`` pairs; non-finite errors are never on the front.

    Returns
    -------
    list of int
        Sorted by cost.
    """
    order = sorted((i for i, (c, e) in enumerate(points) if math.isfinite(e)),
                   key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def cheapest(rows: Sequence[dict[str, Any]], target: float) -> dict[str, Any] | None:
    """The cheapest row whose total relative error is at most ``target``."""
    ok = [r for r in rows if _finite(r["err"]["total"]) and r["err"]["total"] <= target
          and r["setting"]["name"] != REFERENCE]
    return min(ok, key=lambda r: r["cpu_s"]) if ok else None


# ------------------------------------------------------------------ report


def _figure(rows: list[dict[str, Any]], front: list[int], study: Study) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    markers = {"base": "*", "reference": "P", "dt": "o", "C": "s", "n": "D", "L": "^",
               "ladder": "v", "seeds": "X"}
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for knob, mk in markers.items():
        sel = [r for r in rows if r["setting"]["knob"] == knob and _finite(r["err"]["total"])]
        if sel:
            ax.scatter([r["cpu_s"] for r in sel], [100 * r["err"]["total"] for r in sel],
                       marker=mk, s=60 if knob not in ("base", "reference") else 140,
                       label=knob, zorder=3)
            for r in sel:
                ax.annotate(r["setting"]["name"], (r["cpu_s"], 100 * r["err"]["total"]),
                            fontsize=6, xytext=(3, 3), textcoords="offset points")
    fr = [rows[i] for i in front]
    ax.step([r["cpu_s"] for r in fr], [100 * r["err"]["total"] for r in fr], where="post",
            color="k", lw=1, label="Pareto front")
    for t in TARGETS:
        ax.axhline(100 * t, color="grey", lw=0.5, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}")
    # minor labels at 2 and 5 x a power of ten only, so that they do not collide
    sparse = matplotlib.ticker.FuncFormatter(
        lambda v, _: f"{v:g}" if round(v / 10 ** math.floor(math.log10(v))) in (2, 5) else "")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(sparse)
    ax.set_xlabel("CPU seconds of the measurement (all seeds, packing included)")
    ax.set_ylabel(r"relative $\sigma_y$ error, $\sqrt{\mathrm{bias}^2+\mathrm{stat}^2}$ (%)")
    grains = f"{study.grains}, " if study.grains else ""
    ax.set_title(rf"{grains}$\phi$ = {study.phi:g}, $\epsilon$ = {study.eps:g}: "
                 "accuracy against cost")
    ax.legend(fontsize=7)
    fig.tight_layout()
    study.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(study.figure, dpi=120)
    plt.close(fig)


def _pct(x: float, digits: int = 1) -> str:
    return f"{100 * x:+.{digits}f}" if _finite(x) else "n/a"


def percent_size(x: float) -> str:
    """A non-negative error in per cent, without a sign."""
    return f"{100 * x:.1f}" if _finite(x) else "n/a"


def report(results: dict[str, Any], study: Study = STUDIES["2d"]) -> str:
    """Write the figure of ``study`` and return its tables (:attr:`Study.doc`)."""
    done = results["settings"]
    order = [s.name for s in settings(study.name)]
    pending = [n for n in order if n not in done]
    if REFERENCE not in done:
        raise SystemExit("the reference setting is not finished yet: run the study first")
    ref = done[REFERENCE]
    if not _finite(ref["sigma_y"]):
        raise SystemExit(f"the reference ({ref['setting']['label']}) has no sigma_y (flags "
                         f"{', '.join(ref.get('flags', [])) or 'none'}): no bias can be "
                         "measured against it; nothing to report")
    rows = []
    for name in order:
        if name in done and done[name]["setting"]["knob"] != "lead" \
                and "failure" not in done[name]:
            r = done[name]
            rows.append({**r, "err": errors_against(ref, r)})
    # the reference has no bias against itself by definition: neither on the front nor
    # among the cheapest settings
    front = pareto([(r["cpu_s"], math.inf if r["setting"]["name"] == REFERENCE
                     else r["err"]["total"]) for r in rows])
    _figure(rows, front, study)
    total_cpu, unique = 0.0, {}
    for r in done.values():
        unique.update(dict(zip(r["run_ids"], r["cpu_per_run_s"], strict=True)))
        total_cpu += r.get("nve_cpu_s", 0.0)
    total_cpu += sum(unique.values())
    return _markdown(rows, front, ref, done, pending, total_cpu, study)


def contacts(study: Study) -> str:
    """The base's integration and contacts, for the tables."""
    if not study.scene.friction:
        return "velocity Verlet at dt = 0.001, C = 300, n = 1/2"
    c = granular_contact(study.model(Setting("base")))
    return (f"velocity Verlet with rotations (fix nve/sphere) at dt = 0.001, C = 300: "
            f"granular Hertz contacts with k_n = {c.kn:.3g} (matched to Eq. 3 at Fc), "
            f"k_t = {c.kt:.3g}, mu = {c.friction:g}, and the bridges of Eq. 3")


def _markdown(rows: list[dict[str, Any]], front: list[int], ref: dict[str, Any],
              done: dict[str, Any], pending: list[str], total_cpu: float,
              study: Study) -> str:
    grains = f", {study.grains}" if study.grains else ""
    lines = [
        "# Accuracy of sigma_y against its cost" + (f": {study.grains}" if study.grains
                                                    else ""),
        "",
        f"Generated by `{study.command}` "
        f"(numbers in `benchmarks/results/{study.results.name}`; the runs themselves in "
        f"`benchmarks/{study.runs.name}`, not in git). Do not edit by hand; the curated "
        f"page is `{study.page}`.",
        "",
        f"State point phi = {study.phi}, eps = {study.eps}{grains}. Base: "
        f"L = {study.length:g} (N = {study.n_particles(study.length)}), seeds 1-4, the "
        f"quick ladder ({len(QUICK.rates)} rates {QUICK.rates[0]:g} -> {QUICK.rates[-1]:g}, "
        f"strain {QUICK.strain_per_rate[0]:g} per rate, transient "
        f"{QUICK.transient_strain:g}), {contacts(study)}. Each row changes one knob. "
        f"Reference: {ref['setting']['label']} "
        f"(sigma_y = {ref['sigma_y']:.4f} +- {ref['sigma_y_err']:.4f}).",
        "",
        "Errors are relative to the reference sigma_y, in per cent: **bias** = "
        "(sigma_y - sigma_ref)/sigma_ref, followed by its own noise "
        "sqrt(err^2 + err_ref^2)/sigma_ref (a bias smaller than that is not resolved); "
        "**stat** = the setting's statistical error (bootstrap over seeds, never below "
        "the fit's error) over sigma_ref; **total** = sqrt(bias^2 + stat^2), the "
        "root-mean-square error of one measurement with that setting (mean squared "
        "error = squared bias + variance). **CPU s** = process CPU time of the "
        "setting's LAMMPS runs (all seeds, packing included), measured in each worker "
        "with `time.process_time`; runs shared between settings (same parameters, "
        "same run id) are counted in every setting that uses them.",
        "",
        f"Total simulation CPU of the finished study: {total_cpu / 60:.1f} min "
        "(every distinct run once" + (", plus the NVE checks)." if study.nve_check
                                      else ")."),
        "",
        f"![sigma_y error against CPU seconds](figures/{study.figure.name})",
        "",
        "| setting | knob | sigma_y | bias % | stat % | total % | CPU s | "
        + ("NVE error /(N tau) | " if study.nve_check else "")
        + "balance at lowest rate | flags |",
        "| --- | --- | --- | --- | --- | --- | --- | "
        + ("--- | " if study.nve_check else "") + "--- | --- |",
    ]
    on_front = {rows[i]["setting"]["name"] for i in front}
    for r in rows:
        e, s = r["err"], r["setting"]
        nve = f"{r['nve_error']:.2e}" if _finite(r.get("nve_error")) else "-"
        nve = f"{nve} | " if study.nve_check else ""
        bal = (f"{r['balance'][-1]:.3f} +- {r['balance_err'][-1]:.3f}"
               if r["balance"] and _finite(r["balance"][-1]) else "n/a")
        sy = (f"{r['sigma_y']:.4f} +- {r['sigma_y_err']:.4f}" if _finite(r["sigma_y"])
              else "none")
        name = f"**{s['name']}**" if s["name"] in on_front else s["name"]
        label = s["label"].removeprefix(f"{s['name']}: ")
        flags = ", ".join(r["flags"]) or "-"
        lines.append(f"| {name}: {label} | {s['knob']} | {sy} | {_pct(e['bias'])} "
                     f"+- {percent_size(e['bias_err'])} | {percent_size(e['stat'])} | "
                     f"{percent_size(e['total'])} | {r['cpu_s']:.0f} | {nve}{bal} | "
                     f"{flags} |")
    lines += ["", "Bold: on the Pareto front (no finished setting is both cheaper and "
              "more accurate).", ""]
    for t in TARGETS:
        c = cheapest(rows, t)
        lines.append(f"* **Cheapest setting within {100 * t:.0f} %:** " + (
            f"`{c['setting']['name']}` ({c['setting']['label']}), total error "
            f"{100 * c['err']['total']:.1f} %, {c['cpu_s']:.0f} CPU s." if c else
            "none of the finished settings (the reference's own statistical error is "
            f"{100 * ref['sigma_y_err'] / ref['sigma_y']:.1f} %)."))
    lines += ["", "The reference is left out of the front and of these statements: its "
              "bias against itself is zero by definition; its own gap is discussed below. "
              "A total error is only as good as the bias estimate in it, whose noise is the "
              "figure after +- in the bias column."]
    if not study.nve_check:
        lines += balance_table(rows)
    lead = [done[s.name] for s in settings(study.name) if s.knob == "lead" and s.name in done]
    if lead:
        rates = lead[0]["rates"]
        lines += ["", "## Energy balance at the slow rates (the measured lead, reduced)", "",
                  "Ladder " + ", ".join(f"{x:g}" for x in rates) + " /tau, strain "
                  f"{LEAD_LADDER.strain_per_rate[0]:g} per rate (transient "
                  f"{LEAD_LADDER.transient_strain:g}), L = 10, seeds 1-2: ratio W/(D + dU) "
                  "per rate, seed mean +- error; NVE error per particle per tau of the "
                  "integrator, and the shear power per particle at the lowest rate.", "",
                  "| setting | " + " | ".join(f"rate {x:g}" for x in rates)
                  + " | NVE error | shear power at lowest rate | NVE / power | sigma_y "
                  "| CPU s |",
                  "| --- | " + " | ".join("---" for _ in rates) + " | --- | --- | --- | --- "
                  "| --- |"]
        for r in lead:
            cells = " | ".join(f"{b:.3f} +- {e:.3f}" for b, e in
                               zip(r["balance"], r["balance_err"], strict=True))
            nve, pw = r.get("nve_error", float("nan")), r["shear_power_per_particle"][-1]
            lines.append(f"| {r['setting']['label']} | {cells} | {nve:.2e} | {pw:.2e} | "
                         f"{100 * nve / pw:.1f} % | {r['sigma_y']:.4f} +- "
                         f"{r['sigma_y_err']:.4f} | {r['cpu_s']:.0f} |")
    failed = [r for r in done.values() if "failure" in r]
    if failed:
        lines += ["", "Settings that failed (no sigma_y):", ""]
        lines += [f"* `{r['setting']['name']}` ({r['setting']['label']}): {r['failure']}"
                  for r in failed]
    if pending:
        lines += ["", "Settings not run yet (rerun the command to add them): "
                  + ", ".join(f"`{n}`" for n in pending) + "."]
    return "\n".join(lines) + "\n"


def balance_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Markdown lines of the energy balance of every row at each of its rates.

    The columns are the rates of the first row; a row measured at other rates names
    its rate in each cell.
    """
    if not rows:
        return []
    rates = rows[0]["rates"]
    lines = ["", "## Energy balance per rate", "",
             "Ratio W/(D + dU) of the shear work to the measured dissipation (bridge "
             "ruptures, and with friction the friction and damping dissipation measured per "
             "contact) plus the change of the energy, seed mean +- error; the flag "
             "`energy_imbalance@<rate>` marks a ratio more than 5 % from 1.", "",
             "| setting | " + " | ".join(f"rate {x:g}" for x in rates) + " |",
             "| --- | " + " | ".join("---" for _ in rates) + " |"]
    for r in rows:
        own = r["rates"] != rates
        cells = [(f"{b:.3f} +- {e:.3f}" if _finite(b) else "n/a")
                 + (f" at {x:g}" if own else "")
                 for x, b, e in zip(r["rates"], r["balance"], r["balance_err"], strict=True)
                 ] if r["balance"] else ["n/a"] * len(rates)
        lines.append(f"| {r['setting']['name']} | " + " | ".join(cells) + " |")
    return lines


# ------------------------------------------------------------------ main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (at most 2)")
    ap.add_argument("--only", nargs="*", default=None, help="run only these settings")
    ap.add_argument("--report", action="store_true", help="write the tables only, no runs")
    ap.add_argument("--scene", choices=sorted(STUDIES), default="2d",
                    help="the grains: 2d (the paper's disks, default), 3d and 3d_phi0.62 "
                         "(frictionless spheres at phi 0.58 and 0.62), mu0.5 and mu0.1 "
                         "(disks with friction 0.5 at phi 0.8 and 0.1 at phi 0.74)")
    args = ap.parse_args()
    study = STUDIES[args.scene]
    results = load_results(study)
    if not args.report:
        known = {s.name for s in settings(study.name)}
        unknown = set(args.only or ()) - known
        if unknown:
            raise SystemExit(f"unknown settings {sorted(unknown)}; known: {sorted(known)}")
        for s in settings(study.name):
            if s.name in results["settings"] or (args.only and s.name not in args.only):
                continue
            print(f"running {s.name}: {s.label}", flush=True)
            try:
                res = run_setting(s, jobs=min(args.jobs, 2), study=study)
            except Exception as exc:  # a setting that blows up is a result, not a crash
                res = _failed(s, exc)
            results["settings"][s.name] = res
            results["versions"] = versions()
            results["machine"] = machine()
            if study.scene != PAPER_SCENE:
                results["scene"] = study.describe()
            _write_json(study.results, results)
            print(f"  sigma_y = {res['sigma_y']:.4f} +- {res['sigma_y_err']:.4f}, "
                  f"{res['cpu_s']:.0f} CPU s", flush=True)
    if REFERENCE in results["settings"]:
        text = report(results, study)
        study.doc.parent.mkdir(parents=True, exist_ok=True)
        study.doc.write_text(text)
        print(f"written {study.doc} and {study.figure}")


if __name__ == "__main__":
    main()

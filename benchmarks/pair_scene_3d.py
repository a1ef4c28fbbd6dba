"""The 3D and frictional scenes of ``bench_pair.py --part 3d``: variants, checks, ratios.

``bench_pair.py --part 3d`` runs the machinery of ``bench_pair.py`` (fresh ``lmp``
processes, LAMMPS's ``Loop time``, CPU-time throughput, interleaved repeats, newton on
and off) on sheared packings of spheres, with the variants of ``bench_pair.VARIANTS_3D``:

* the frictionless styles of the 2D table: ``hertz/capillary`` with bridges (with and
  without ghost velocities), ``hertz/capillary dry`` (eps = 0),
  ``gran/hertz/history`` (the reference of the ratios) and ``granular`` with no
  tangential force, all with ``fix nve``;
* the frictional scene of wetgran's granular runs (``inputs/shear_setup.lmp`` with
  ``contact granular``): ``pair_style hybrid/overlay granular hertz/capillary``, the
  bridges from ``hertz/capillary`` with C = 0 and the contacts from ``granular`` with
  ``linear_history`` friction (:func:`friction_styles`), against ``granular`` alone
  with the same contacts, and against ``hybrid/overlay`` without bridges (eps = 0),
  all with ``fix nve/sphere``;
* the bridges' own cost on the wet trajectory: the wet scene under
  ``hybrid/scaled 1.0 granular 1.0 hertz/capillary``, and the same with a second,
  identical ``hertz/capillary`` weighted 0 (its own bridge store, no force: the same
  trajectory), whose extra time is that of one ``hertz/capillary`` in the scene
  (:func:`bridge_cost_percent`).

This module holds what is particular to that part: the frictional pair commands, and
the table (:func:`print_scenes`) with the ratios, the cost of the bridges, the checks
of identical trajectories and the design goals (:data:`GOALS`).
"""

from __future__ import annotations

from typing import Any

from wetgran.params import GranularContact

__all__ = ["EARLY", "EARLY_TOLERANCE", "FRICTIONLESS_3D", "GOALS", "REFERENCE_3D",
           "SAME_TRAJECTORY_3D", "SCENE_COST", "SHADOW", "bridge_cost_percent",
           "friction_styles", "print_scenes"]

REFERENCE_3D = "gran/hertz/history"
"""The reference of the ratios."""

FRICTIONLESS_3D = ("hertz/capillary", "hertz/capillary vel no", "hertz/capillary dry",
                   REFERENCE_3D, "granular")
"""The variants of the 2D table (``bench_pair.VARIANTS``) that run in 3D too; then come
the frictional ones (:func:`friction_styles`, with ``fix nve/sphere``)."""

SAME_TRAJECTORY_3D = (("hertz/capillary", "hertz/capillary vel no"),
                      ("hertz/capillary dry", REFERENCE_3D, "granular"),
                      ("hybrid/overlay dry", "granular friction"),
                      ("hybrid/overlay", "hybrid/scaled", "hybrid/scaled shadow"))
"""Groups of variants that compute the same forces, so the same trajectory."""

SCENE_COST = ("hybrid/overlay", "granular friction")
"""The frictional wet scene and the same contacts without bridges: what the wet scene
costs over the dry one (a different trajectory: the bridges hold the contacts)."""

SHADOW = ("hybrid/scaled shadow", "hybrid/scaled")
"""The wet scene with a second ``hertz/capillary`` weighted 0, and without it: the
difference is the time of one ``hertz/capillary`` on the wet trajectory."""

HYBRID_COST = ("hybrid/overlay dry", "granular friction")
"""``hybrid/overlay`` without bridges and ``granular`` alone: the cost of the overlay."""

EARLY = 100
"""Steps between the 17-digit kinetic energies of the warm-up (``bench_deck(early=...)``)."""

EARLY_TOLERANCE = 1e-9
"""Largest relative spread of the kinetic energy at step :data:`EARLY` within a group of
:data:`SAME_TRAJECTORY_3D`: round-off differences start at 1e-16 and grow, a different
force shows at once."""

GOALS = {"ratio": 1.3, "bridge_cost_percent": 25.0}
"""Design goals: ``hertz/capillary`` at >= 1.3 x the CPU-time throughput of
``gran/hertz/history``; the bridges adding <= 25 % to the CPU time per step of
``granular`` with friction, on the same (wet) trajectory (:func:`bridge_cost_percent`)."""


def friction_styles(contact: GranularContact, fc: float, eps: float) -> dict[str, list[str]]:
    """Pair commands of the frictional variants, as ``inputs/shear_setup.lmp`` writes them.

    Parameters
    ----------
    contact
        The granular contacts (``wetgran.params.granular_contact`` of the model).
    fc, eps
        Capillary force and rupture energy of the bridges of ``hybrid/overlay``.
    """
    granular = (f"hertz {contact.kn!r} {contact.restitution!r} tangential linear_history "
                f"{contact.kt!r} 0.0 {contact.friction!r} damping coeff_restitution")
    bridges = "hertz/capillary exponent 1.5"
    overlay = f"pair_style hybrid/overlay granular {bridges}"
    scaled = f"pair_style hybrid/scaled 1.0 granular 1.0 {bridges}"
    wet = f"0.0 {fc!r} {eps!r}"
    return {
        "hybrid/overlay": [overlay, f"pair_coeff * * hertz/capillary {wet}",
                           f"pair_coeff * * granular {granular}"],
        "hybrid/overlay dry": [overlay, "pair_coeff * * hertz/capillary 0.0 0.0 0.0",
                               f"pair_coeff * * granular {granular}"],
        "granular friction": ["pair_style granular", f"pair_coeff * * {granular}"],
        "hybrid/scaled": [scaled, f"pair_coeff * * hertz/capillary {wet}",
                          f"pair_coeff * * granular {granular}"],
        "hybrid/scaled shadow": [f"{scaled} 0.0 {bridges}",
                                 f"pair_coeff * * hertz/capillary 1 {wet}",
                                 f"pair_coeff * * hertz/capillary 2 {wet}",
                                 f"pair_coeff * * granular {granular}"],
    }


def spread(values: list[float]) -> float:
    """Relative spread ``(max - min) / |first|`` (NaN where a value is missing)."""
    if not values or any(v != v for v in values) or values[0] == 0.0:
        return float("nan")
    return (max(values) - min(values)) / abs(values[0])


def same_trajectory(variants: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The check of every group of :data:`SAME_TRAJECTORY_3D` at one size and newton.

    ``agree`` is true where the kinetic energies at step :data:`EARLY` of the first
    runs of the group's variants spread by at most :data:`EARLY_TOLERANCE`, and every
    repeat of a variant gave its first run's value to the last bit.
    """
    out = []
    for group in SAME_TRAJECTORY_3D:
        early = [variants[v]["runs"][0]["ke_early"] for v in group]
        repeatable = all(run["ke_early"] == variants[v]["runs"][0]["ke_early"]
                         for v in group for run in variants[v]["runs"])
        final = [variants[v]["ke_final"] for v in group]
        early_spread = spread(early)
        out.append({"variants": list(group), "ke_early": early, "early_spread": early_spread,
                    "repeats_identical": repeatable, "ke_final": final,
                    "final_spread": spread(final),
                    "agree": bool(early_spread <= EARLY_TOLERANCE and repeatable)})
    return out


def cost_percent(variants: dict[str, dict[str, Any]], pair: tuple[str, str]) -> float:
    """Per cent of CPU time per atom-step that ``pair[0]`` adds to ``pair[1]``."""
    wet, dry = (variants[name]["cpu_throughput"] for name in pair)
    return 100.0 * (dry / wet - 1.0)


def bridge_cost_percent(variants: dict[str, dict[str, Any]]) -> float:
    """Per cent that the bridges add to ``granular`` on the wet scene's own trajectory.

    The time of one ``hertz/capillary`` in the scene is the CPU time per atom-step of
    ``hybrid/scaled shadow`` less that of ``hybrid/scaled`` (:data:`SHADOW`); the
    contacts' time is that of the wet scene (``hybrid/overlay``) less it.
    """
    shadow, scaled = (1.0 / variants[name]["cpu_throughput"] for name in SHADOW)
    bridges = shadow - scaled
    return 100.0 * bridges / (1.0 / variants["hybrid/overlay"]["cpu_throughput"] - bridges)


def print_scenes(table: dict[str, dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """Print the 3D table; add to ``table`` the ratios and checks; return the verdicts.

    Per newton setting and size, every variant gets ``cpu_ratio`` (CPU-time throughput
    over that of :data:`REFERENCE_3D`) and ``ns_per_atom_step``; the size gets
    ``_bridge_cost_percent`` (:func:`bridge_cost_percent`), ``_scene_cost_percent``
    (:data:`SCENE_COST`), ``_hybrid_cost_percent`` (:data:`HYBRID_COST`) and
    ``_same_trajectory`` (:func:`same_trajectory`).  The
    returned verdicts say whether each goal of :data:`GOALS` holds at every size and
    newton setting, and whether every check of identical trajectories passed.
    """
    print(f"\n{'newton':<6} {'size':<6} {'N':>6} {'variant':<24} {'CPU Mat-st/s':>12} "
          f"{'/gran':>6} {'CPU':>5} {'ns/at-st':>8} {'Pair%':>6} {'Neigh%':>6} "
          f"{'Modif%':>6} {'z':>5} {'z_b':>5}")
    ratios, costs, scenes, checks = [], [], [], []
    for newton, sizes in table.items():
        for size_key, variants in sizes.items():
            ref = variants[REFERENCE_3D]["cpu_throughput"]
            for name, s in variants.items():
                if name.startswith("_"):
                    continue
                s["cpu_ratio"] = s["cpu_throughput"] / ref
                s["ns_per_atom_step"] = 1e9 / s["cpu_throughput"]
                print(f"{newton:<6} {size_key:<6} {s['atoms']:>6} {name:<24} "
                      f"{s['cpu_throughput'] / 1e6:>12.3f} {s['cpu_ratio']:>6.2f} "
                      f"{s['cpu_share']:>5.2f} {s['ns_per_atom_step']:>8.1f} "
                      f"{s['percent']['Pair']:>6.1f} {s['percent']['Neigh']:>6.1f} "
                      f"{s['percent']['Modify']:>6.1f} {s['contacts_per_atom']:>5.2f} "
                      f"{s['bridges_per_atom']:>5.2f}"
                      f"{'  (contended)' if s.get('contended') else ''}")
            variants["_bridge_cost_percent"] = bridge_cost_percent(variants)
            variants["_scene_cost_percent"] = cost_percent(variants, SCENE_COST)
            variants["_hybrid_cost_percent"] = cost_percent(variants, HYBRID_COST)
            variants["_same_trajectory"] = same_trajectory(variants)
            ratios += [variants[v]["cpu_ratio"] for v in ("hertz/capillary",
                                                          "hertz/capillary vel no")]
            costs.append(variants["_bridge_cost_percent"])
            scenes.append(variants["_scene_cost_percent"])
            print(f"{newton:<6} {size_key:<6} bridges add {costs[-1]:.1f} % to granular "
                  f"with friction on the wet trajectory; the wet scene costs "
                  f"{scenes[-1]:.1f} % more than the dry one (hybrid/overlay without "
                  f"bridges: {variants['_hybrid_cost_percent']:.1f} %)")
            for check in variants["_same_trajectory"]:
                checks.append(check["agree"])
                print(f"{newton:<6} {size_key:<6} {' = '.join(check['variants'])}: KE at step "
                      f"{EARLY} spread {check['early_spread']:.1e}, at the end "
                      f"{check['final_spread']:.1e}: "
                      + ("same trajectory" if check["agree"] else
                         "MISMATCH (the forces differ, or a repeat did)"))
    verdicts = {
        "ratio_min": min(ratios), "ratio_met": min(ratios) >= GOALS["ratio"],
        "bridge_cost_max_percent": max(costs),
        "bridge_cost_met": max(costs) <= GOALS["bridge_cost_percent"],
        "scene_cost_max_percent": max(scenes),
        "same_trajectories": all(checks),
    }
    print(f"goal hertz/capillary >= {GOALS['ratio']} x {REFERENCE_3D}: "
          f"{'met' if verdicts['ratio_met'] else 'NOT met'} (smallest ratio "
          f"{verdicts['ratio_min']:.2f}); goal bridges <= {GOALS['bridge_cost_percent']:g} %: "
          f"{'met' if verdicts['bridge_cost_met'] else 'NOT met'} (largest "
          f"{verdicts['bridge_cost_max_percent']:.1f} %); identical trajectories: "
          f"{'all agree' if verdicts['same_trajectories'] else 'MISMATCH'}")
    return verdicts

"""Tests of benchmarks/pair_scene_3d.py: the frictional variants and the bridges' cost."""

from __future__ import annotations

import pair_scene_3d as scene
import pytest

from wetgran.params import GranularContact


def _variants(**ns_per_atom_step: float) -> dict[str, dict[str, float]]:
    names = {"overlay": "hybrid/overlay", "scaled": "hybrid/scaled",
             "shadow": "hybrid/scaled shadow"}
    return {names[k]: {"cpu_throughput": 1e9 / v} for k, v in ns_per_atom_step.items()}


@pytest.mark.parametrize(("overlay", "scaled", "shadow", "percent"), [
    (400.0, 450.0, 500.0, 100.0 * 50.0 / 350.0),
    (400.0, 420.0, 420.0, 0.0),
    (300.0, 310.0, 460.0, 100.0),
])
def test_bridge_cost_is_the_shadows_time_over_the_contacts(
        overlay: float, scaled: float, shadow: float, percent: float) -> None:
    """One hertz/capillary's time (shadow - scaled) over the rest of the wet scene."""
    v = _variants(overlay=overlay, scaled=scaled, shadow=shadow)
    assert scene.bridge_cost_percent(v) == pytest.approx(percent)


def test_the_shadow_is_a_second_weightless_instance() -> None:
    """The shadow variant: the wet scene's styles plus a second hertz/capillary weighted
    0, with the same coefficients as the first; the scaled one weights every style 1."""
    contact = GranularContact(kn=1e4, kt=292.4, friction=0.3, restitution=1.0)
    styles = scene.friction_styles(contact, 1.0, 0.01)
    scaled, shadow = styles["hybrid/scaled"], styles["hybrid/scaled shadow"]
    assert scaled[0] == ("pair_style hybrid/scaled 1.0 granular 1.0 hertz/capillary "
                         "exponent 1.5")
    assert shadow[0] == scaled[0] + " 0.0 hertz/capillary exponent 1.5"
    wet = styles["hybrid/overlay"][1].split("hertz/capillary", 1)[1]
    assert shadow[1:3] == [f"pair_coeff * * hertz/capillary 1{wet}",
                           f"pair_coeff * * hertz/capillary 2{wet}"]
    assert shadow[3] == scaled[2] == styles["hybrid/overlay"][2]
    assert ("hybrid/overlay", "hybrid/scaled", "hybrid/scaled shadow") in \
        scene.SAME_TRAJECTORY_3D

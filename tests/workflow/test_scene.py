"""Tests of wetgran.scene and wetgran.constants.phi_rcp_of: the scene of a measurement,
read from its name, its ``phi_rcp`` and the rule that keeps a fit to one scene.

No LAMMPS: the fits are of synthetic points.
"""

from __future__ import annotations

import math

import pytest

from wetgran.constants import PHI_RCP, PHI_RCP_3D, phi_rcp_of
from wetgran.reduce.scaling import ScalingPoint, fit_eq7, fit_phase_diagram
from wetgran.results.schema import measurement_key
from wetgran.scene import PAPER_SCENE, Scene, one_scene

SCENES = [({}, 0.84), ({"dimension": 3}, 0.64), ({"friction": 0.5}, 0.84),
          ({"restitution": 0.9}, 0.84), ({"dimension": 3, "friction": 0.5, "restitution": 0.7},
                                         0.64)]


@pytest.mark.parametrize(("kwargs", "phi_rcp"), SCENES)
def test_phi_rcp_by_scene(kwargs: dict[str, float], phi_rcp: float) -> None:
    """0.84 for disks, 0.640 for spheres; friction and restitution leave it."""
    scene = Scene(**kwargs)
    assert scene.phi_rcp == phi_rcp == phi_rcp_of(scene.dimension)
    assert scene.phi_rcp == (PHI_RCP_3D if scene.dimension == 3 else PHI_RCP)


@pytest.mark.parametrize("dimension", [1, 4])
def test_another_dimension_has_no_phi_rcp(dimension: int) -> None:
    with pytest.raises(ValueError, match=rf"dimension = {dimension} is not one of 2, 3: give 2 "
                                         r"\(disks\) or 3 \(spheres\)"):
        phi_rcp_of(dimension)
    with pytest.raises(ValueError, match=rf"dimension = {dimension} is not one of 2, 3"):
        Scene(dimension)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({}, "2d"), ({"dimension": 3}, "3d"), ({"friction": 0.5}, "mu0.5"),
    ({"restitution": 0.9}, "e0.9"), ({"dimension": 3, "friction": 0.5, "restitution": 0.7},
                                     "3d_mu0.5_e0.7")])
@pytest.mark.parametrize("eps", [0.01, 1e-05])
def test_the_name_of_a_measurement_gives_back_its_scene(kwargs: dict[str, float], name: str,
                                                        eps: float) -> None:
    key = measurement_key(0.6, eps, 8.0, **kwargs)
    scene = Scene.of_key(key)
    assert scene == Scene(**kwargs)
    assert key.endswith(scene.suffix) and scene.name == name
    assert Scene.of_name(name) == scene
    assert Scene.from_json(scene.to_json()) == scene


@pytest.mark.parametrize("key", ["phi0.8_eps0.01_L20", "a", "phi0.8_eps0.01", "",
                                 "phi0.8_eps0.01_L20_mux"])
def test_a_name_without_a_scene_is_the_papers(key: str) -> None:
    assert Scene.of_key(key) == PAPER_SCENE == Scene.from_json({})


@pytest.mark.parametrize("name", ["", "paper", "4d", "mu0", "2d_mu0.5", "mux", "3d_e0.7_mu0.5"])
def test_a_wrong_scene_name_is_refused(name: str) -> None:
    with pytest.raises(ValueError, match=rf"scene = '{name}' is not the name of a scene: give "
                                         r"2d \(the paper's disks\) or .*e\.g\. 3d, mu0\.5"):
        Scene.of_name(name)


def test_one_scene_refuses_a_mix_and_names_each_scene() -> None:
    keys = ["phi0.8_eps0.01_L20", "phi0.6_eps0.05_L8_3d", "phi0.5_eps0.05_L8_3d"]
    assert one_scene(keys[1:], "x", "y") == Scene(3)
    assert one_scene([], "x", "y") == PAPER_SCENE
    with pytest.raises(ValueError, match=r"^the file mixes 2 scenes \(1 of scene 2d \(dimension "
                       r"2, friction 0, restitution 1; e\.g\. phi0\.8_eps0\.01_L20\); 2 of "
                       r"scene 3d \(dimension 3, .*e\.g\. phi0\.6_eps0\.05_L8_3d\)\): Eqs\. 6 "
                       r"and 7 are fitted to one scene at a time; do this$"):
        one_scene(keys, "the file", "do this")


def _points(suffix: str) -> list[ScalingPoint]:
    """Four points with a yield stress, named for the scene of ``suffix``."""
    values = [(0.5, 0.02, 0.1), (0.5, 0.05, 0.17), (0.58, 0.02, 0.2), (0.58, 0.05, 0.33)]
    return [ScalingPoint(f"phi{p:g}_eps{e:g}_L8{suffix}", p, e, s, 0.05 * s)
            for p, e, s in values]


@pytest.mark.parametrize(("suffix", "phi_rcp"), [("", 0.84), ("_3d", 0.64), ("_mu0.5", 0.84),
                                                 ("_3d_mu0.5", 0.64)])
def test_the_phase_diagram_fit_takes_the_phi_rcp_of_its_scene(suffix: str,
                                                              phi_rcp: float) -> None:
    points = _points(suffix)
    fits = fit_phase_diagram(points)
    assert fits.phi_rcp == phi_rcp and fits.scene == Scene.of_key(points[0].key)
    args = ([p.phi for p in points], [p.eps for p in points], [p.sigma_y for p in points],
            [p.sigma_y_err for p in points])
    assert fits.eq7 is not None and fits.eq7.fit == fit_eq7(*args, phi_rcp)
    other = fit_eq7(*args, PHI_RCP + PHI_RCP_3D - phi_rcp)  # the other dimension's
    assert not math.isclose(fits.eq7.fit.prefactor, other.prefactor, rel_tol=0.05)
    assert fits.free_exponents is not None
    assert fit_phase_diagram(points, 0.7).phi_rcp == 0.7  # given: it wins


def test_the_phase_diagram_fit_refuses_points_of_two_scenes() -> None:
    with pytest.raises(ValueError, match=r"^the phase-diagram fit mixes 2 scenes \(4 of scene "
                                         r"2d .*; 4 of scene 3d .*\): .*fit the measurements "
                                         r"of each scene on their own$"):
        fit_phase_diagram(_points("") + _points("_3d"))

"""Tests of wetgran.report with the scene of the measurements: a report of spheres takes
their ``phi_rcp``; a report of several scenes is refused.

The spheres are a tiny but real sweep (``spheres`` in conftest.py).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import h5py
import pytest

import wetgran.report as report_module
from wetgran import cli
from wetgran.constants import PHI_RCP_3D
from wetgran.phase_data import export_phase_diagram
from wetgran.reduce.scaling import eq7_basis
from wetgran.report import format_pm, make_report
from wetgran.results.schema import PhaseDiagram


def _stub(m: Any, path: Path) -> Path:
    """Stand-in for the per-measurement figures (tested in test_report.py)."""
    path.write_bytes(b"\x89PNG\r\n\x1a\n")
    return path


@pytest.fixture(autouse=True)
def fast_report(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("plot_fig1", "plot_fig2", "plot_ladder", "plot_energy_balance"):
        monkeypatch.setattr(report_module, name, _stub)


@pytest.mark.parametrize("source", ["h5", "json"])
def test_a_report_of_spheres_takes_their_phi_rcp(source: str, spheres: tuple[Path, PhaseDiagram],
                                                 tmp_path: Path) -> None:
    path, diagram = spheres
    if source == "json":
        path = tmp_path / "spheres.json"
        export_phase_diagram([spheres[0]], path)
    text = make_report(path, tmp_path / "rep").markdown.read_text()
    assert ("Scene: dimension 3, friction 0, restitution 1 (the paper's: dimension 2, "
            "friction 0, restitution 1); Eqs. 6 and 7 with φ_rcp = 0.64.") in text
    assert "(φ/(φ_rcp − φ))^(2/3) φ² with φ_rcp = 0.64 and the paper's B" in text
    assert f"Eq. 7 B = {format_pm(diagram.B, diagram.B_err)}" in text
    assert "| 0.64 (fixed) |" in text  # Eq. 7 with free exponents at the spheres' phi_rcp
    for m in diagram.measurements:  # B_meas of each point, the last column of the Eq. 7 table
        basis = eq7_basis(m.phi, m.eps, PHI_RCP_3D)
        row = next(line for line in text.splitlines() if line.startswith(f"| {m.key} |")
                   and "Eq. 7" not in line and line.count("|") == 11)
        assert row.endswith(f"| {format_pm(m.sigma_y / basis, m.sigma_y_err / basis)} |")


def test_a_phase_diagram_fitted_with_another_phi_rcp_is_not_used(
        spheres: tuple[Path, PhaseDiagram], tmp_path: Path) -> None:
    """A ``/phase_diagram`` of spheres stored without ``phi_rcp`` was fitted with the
    disks' 0.84 (before the scene's was used): the report fits its own."""
    path = tmp_path / "stale.h5"
    shutil.copyfile(spheres[0], path)
    with h5py.File(path, "a") as f:
        f["phase_diagram"].attrs["eq7_B"] = 123.0
        del f["phase_diagram"].attrs["phi_rcp"]
    text = make_report(path, tmp_path / "rep").markdown.read_text()
    assert ("The `/phase_diagram` group was fitted with φ_rcp = 0.84, not this scene's 0.64: "
            "it is not used; the prefactors below are fitted here.") in text
    _, diagram = spheres
    assert f"- B used in Fig. 5: {format_pm(diagram.B, diagram.B_err)} (fitted here" in text
    assert "From `/phase_diagram`" not in text and "(phase_diagram;" not in text


def test_a_report_of_two_scenes_is_refused(mixed_scenes: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"^'.*mixed\.h5' mixes 2 scenes \(4 of scene 3d .*; 1 "
                       r"of scene 2d .*\): Eqs\. 6 and 7 are fitted to one scene at a time; "
                       r"export each scene to a document of its own \('wetgran export FILE "
                       r"--scene NAME --out NAME\.json'\) and report that$"):
        make_report(mixed_scenes, tmp_path / "rep")
    assert not (tmp_path / "rep").exists()
    assert cli.main(["report", str(mixed_scenes), "--out", str(tmp_path / "rep")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1

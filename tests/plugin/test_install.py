"""The install path: CMake's check of the lammps wheel, and where the plugin is found.

The CMake tests run the real configure step of ``CMakeLists.txt`` (the one
scikit-build-core runs for ``pip install .``) with the Python of this
environment; a wrong lammps version is a real ``lammps`` distribution of
another version placed first on ``PYTHONPATH``.  The full wheel build and
fresh-venv smoke test is ``.ci/wheel_smoke``.
"""

from __future__ import annotations

import importlib.metadata
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import wetgran.engine as engine
from wetgran.engine import PLUGIN_NAME, StalePluginWarning

ROOT = Path(__file__).resolve().parents[2]
OTHER_VERSION = "2024.8.29.0.0"


def _pyproject() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)


def _lammps_pins(requirements: list[str]) -> list[str]:
    return [r for r in requirements if r.replace(" ", "").startswith("lammps[")]


PIN = _lammps_pins(_pyproject()["project"]["dependencies"])[0].split("==")[1]


def test_lammps_pin_is_exact_and_the_same_for_build_and_run() -> None:
    data = _pyproject()
    build = _lammps_pins(data["build-system"]["requires"])
    run = _lammps_pins(data["project"]["dependencies"])
    assert build == run == [f"lammps[mpi]=={PIN}"]
    assert importlib.metadata.version("lammps") == PIN  # this environment follows the pin


def _cmake() -> str:
    local = Path(sys.executable).with_name("cmake")
    found = str(local) if local.is_file() else shutil.which("cmake")
    assert found, "no cmake: install it with 'pip install cmake' (make install does)"
    return found


def _configure(source: Path, build: Path, python: str,
               env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([_cmake(), "-S", str(source), "-B", str(build),
                           f"-DPython3_EXECUTABLE={python}"],
                          capture_output=True, text=True, env=env, timeout=120)


def _error_line(res: subprocess.CompletedProcess[str]) -> str:
    """The one line of wetgran's configure error."""
    lines = [ln.strip() for ln in res.stderr.splitlines() if ln.strip().startswith("wetgran:")]
    assert res.returncode != 0 and len(lines) == 1, res.stdout[-2000:] + res.stderr
    return lines[0]


def _fake_lammps(tmp_path: Path, version: str) -> Path:
    """A ``lammps`` distribution of another version, importable from the returned dir."""
    site = tmp_path / "fake-site"
    (site / "lammps").mkdir(parents=True)
    (site / "lammps" / "__init__.py").write_text("")
    info = site / f"lammps-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: lammps\nVersion: {version}\n")
    return site


def test_configure_against_the_pinned_wheel(tmp_path: Path) -> None:
    res = _configure(ROOT, tmp_path / "build", sys.executable)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert f"LAMMPS 22 Jul 2025 (wheel {PIN})" in res.stdout


def test_configure_with_another_lammps_names_both_versions(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(_fake_lammps(tmp_path, OTHER_VERSION)))
    line = _error_line(_configure(ROOT, tmp_path / "build", sys.executable, env))
    assert f"is {OTHER_VERSION}, but the plugin must be built against lammps {PIN}" in line
    assert f"'lammps[mpi]=={PIN}'" in line


def test_configure_without_lammps_says_how(tmp_path: Path) -> None:
    # the same Python without site-packages: no lammps wheel at all
    python = tmp_path / "python-no-site"
    python.write_text(f'#!/bin/sh\nexec "{sys.executable}" -S "$@"\n')
    python.chmod(0o755)
    line = _error_line(_configure(ROOT, tmp_path / "build", str(python)))
    assert f"no lammps wheel found by {python}" in line
    assert f"lammps {PIN} (pinned in pyproject.toml)" in line and "pip install ." in line


@pytest.mark.parametrize("build_pin", [f"lammps[mpi]=={OTHER_VERSION}", "lammps[mpi]>=2025"])
def test_configure_rejects_an_inexact_or_split_pin(tmp_path: Path, build_pin: str) -> None:
    source = tmp_path / "src"
    source.mkdir()
    shutil.copy(ROOT / "CMakeLists.txt", source)
    shutil.copytree(ROOT / "cmake", source / "cmake")
    text = (ROOT / "pyproject.toml").read_text()
    old = f'requires = ["scikit-build-core>=0.10", "lammps[mpi]=={PIN}"]'
    assert old in text
    (source / "pyproject.toml").write_text(text.replace(old, old.replace(f"lammps[mpi]=={PIN}",
                                                                          build_pin)))
    line = _error_line(_configure(source, tmp_path / "build", sys.executable))
    assert "pyproject.toml must pin lammps exactly" in line and build_pin in line


# --- where the plugin is found -------------------------------------------------------------

def _record_plugin() -> Path:
    """The plugin as listed in the installed wetgran distribution (wheel or editable)."""
    files = importlib.metadata.files("wetgran") or []
    listed = [f for f in files if f.name == PLUGIN_NAME]
    assert len(listed) == 1, "wetgran is installed without its plugin: run 'make install'"
    return Path(str(listed[0].locate())).resolve()


@pytest.mark.parametrize("layout", ["package_dir", "distribution_files", "env_variable"])
def test_plugin_discovery(layout: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Wheel or source-tree layout (``wetgran/_plugin``), editable install (the
    distribution's file list), and ``WETGRAN_PLUGIN``, each winning over the next."""
    real = _record_plugin()
    package = tmp_path / "site-packages" / "wetgran"
    monkeypatch.setattr(engine, "_PACKAGE_DIR", package)
    monkeypatch.delenv("WETGRAN_PLUGIN", raising=False)
    if layout != "distribution_files":
        (package / "_plugin").mkdir(parents=True)
        shutil.copy(real, package / "_plugin" / PLUGIN_NAME)
    if layout == "package_dir":
        expected = package / "_plugin" / PLUGIN_NAME
    elif layout == "distribution_files":
        expected = real
    else:
        expected = tmp_path / "elsewhere" / PLUGIN_NAME
        expected.parent.mkdir()
        shutil.copy(real, expected)
        monkeypatch.setenv("WETGRAN_PLUGIN", str(expected))
    assert engine.plugin_path() == expected.resolve()
    assert engine.plugin_dir() == str(expected.resolve().parent)


def test_entry_point_gives_the_installed_plugin_dir() -> None:
    (ep,) = [e for e in importlib.metadata.entry_points(group="lammps.plugins")
             if e.name == "wetgran"]
    directory = Path(ep.load()())
    assert (directory / PLUGIN_NAME).resolve() == _record_plugin()


def test_installed_plugin_is_not_older_than_its_sources() -> None:
    """After a change of the C++ sources the installed plugin is stale until rebuilt."""
    stale = [p.name for p in engine.stale_sources(_record_plugin())]
    assert not stale, f"{', '.join(stale)} changed after the plugin was built: run 'make install'"


def test_stale_plugin_warns_how_to_rebuild(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    checkout = tmp_path / "checkout"
    package = checkout / "workflow" / "wetgran"
    (package / "_plugin").mkdir(parents=True)
    (checkout / "lammps_plugin").mkdir()
    plugin = package / "_plugin" / PLUGIN_NAME
    shutil.copy(_record_plugin(), plugin)
    (checkout / "CMakeLists.txt").write_text("")
    source = checkout / "lammps_plugin" / "pair_new.cpp"
    source.write_text("")
    built = plugin.stat().st_mtime
    os.utime(checkout / "CMakeLists.txt", (built - 10, built - 10))
    os.utime(source, (built + 10, built + 10))  # edited after the build
    monkeypatch.setattr(engine, "_PACKAGE_DIR", package)
    monkeypatch.delenv("WETGRAN_PLUGIN", raising=False)
    with pytest.warns(StalePluginWarning, match=r"older than pair_new\.cpp: .*'make install'"):
        assert engine.plugin_path() == plugin.resolve()
    os.utime(source, (built - 10, built - 10))
    assert engine.stale_sources(plugin) == []

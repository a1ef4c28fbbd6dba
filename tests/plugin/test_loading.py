"""Ways to get the plugin into LAMMPS: Python launcher, plugin load, LAMMPS_PLUGIN_PATH."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import wetgran
from wetgran.engine import PluginNotFoundError, plugin_dir

DECK = """
units lj
dimension 2
atom_style sphere
region box block 0 6 0 6 -0.5 0.5
create_box 1 box
create_atoms 1 single 1.0 1.0 0.0 units box
create_atoms 1 single 1.9 1.0 0.0 units box
set type 1 diameter 1.0
pair_style hertz/capillary exponent 0.5
pair_coeff * * 1000 1 0.01
compute c all pair hertz/capillary
thermo_style custom step pe c_c[1]
run 0
print "BRIDGES $(c_c[1])"
"""


def test_plugin_path_is_absolute_and_built() -> None:
    path = wetgran.plugin_path()
    assert path.is_absolute() and path.is_file() and path.name == "wetgranplugin.so"
    assert plugin_dir() == str(path.parent)


def test_missing_plugin_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import wetgran.engine as engine

    monkeypatch.setenv("WETGRAN_PLUGIN", str(tmp_path / "nowhere.so"))
    monkeypatch.setattr(engine, "_PACKAGE_DIR", tmp_path / "pkg" / "wetgran")
    monkeypatch.setattr(engine, "_installed_plugin", lambda: None)
    with pytest.raises(PluginNotFoundError, match=r"nowhere\.so.*'pip install \.'"):
        engine.plugin_path()


def test_launch_knows_the_style(make_lmp: Callable[..., Any]) -> None:
    lmp = make_lmp()
    assert lmp.has_style("pair", "hertz/capillary")
    lmp.commands_string(DECK)
    assert lmp.extract_compute("c", 0, 1)[0] == 1.0  # one contact, one bridge


def _binary_lmp() -> Path:
    """The LAMMPS executable inside the wheel (not the Python entry-point wrapper)."""
    import importlib.util

    spec = importlib.util.find_spec("lammps")
    assert spec is not None and spec.origin is not None
    return Path(spec.origin).parent / "lmp"


def _mpi_env() -> dict[str, str]:
    env = dict(os.environ)
    lib = str(Path(sys.prefix) / "lib")
    old = env.get("LD_LIBRARY_PATH")
    env["LD_LIBRARY_PATH"] = f"{lib}:{old}" if old else lib
    env.pop("LAMMPS_PLUGIN_PATH", None)
    return env


@pytest.mark.parametrize("how", ["plugin_load", "plugin_path_env", "entry_point"])
def test_plain_lammps_loads_the_plugin(how: str, tmp_path: Path) -> None:
    deck = tmp_path / "in.lmp"
    env = _mpi_env()
    text = DECK
    if how == "plugin_load":
        text = f"plugin load {wetgran.plugin_path()}\n" + DECK
        cmd = [str(_binary_lmp())]
    elif how == "plugin_path_env":
        env["LAMMPS_PLUGIN_PATH"] = plugin_dir()
        cmd = [str(_binary_lmp())]
    else:  # the wheel's lmp wrapper reads the lammps.plugins entry point
        cmd = [str(Path(sys.executable).with_name("lmp"))]
    deck.write_text(text)
    res = subprocess.run([*cmd, "-in", str(deck), "-log", "none"], capture_output=True,
                         text=True, env=env, cwd=tmp_path, timeout=60)
    assert res.returncode == 0, res.stdout[-1500:] + res.stderr
    assert "BRIDGES 1" in res.stdout


def test_plain_lammps_without_plugin_fails(tmp_path: Path) -> None:
    """Control: the binary alone does not know the style, so the tests above mean something."""
    deck = tmp_path / "in.lmp"
    deck.write_text(DECK)
    res = subprocess.run([str(_binary_lmp()), "-in", str(deck), "-log", "none"],
                         capture_output=True, text=True, env=_mpi_env(), cwd=tmp_path, timeout=60)
    assert res.returncode != 0
    assert "hertz/capillary" in res.stdout + res.stderr

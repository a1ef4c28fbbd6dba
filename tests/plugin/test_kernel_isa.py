"""The two copies of the hot loops give the same results to the bit.

``pair_style hertz/capillary`` and ``fix nve/gear`` compile their per-step
loops twice (``lammps_plugin/kernel_isa.h``): for the baseline x86-64 and for
x86-64-v3 (AVX2, BMI2), chosen from the CPU at run time, or by the
environment variable ``WETGRAN_KERNEL`` (``auto``, ``baseline``,
``x86-64-v3``).  The plugin is built without fused multiply-adds
(``-ffp-contract=off``), so both copies must do the same IEEE operations in
the same order.  The pair loop also has a copy for one coefficient set
(``pair_coeff * *``), which reads no atom types.

The tests compare the copies exactly (no tolerance): forces, energies and
virials of static packings in 2D and 3D for every exponent path, and the
sheared wet system of :mod:`test_correctness` (bridges forming and rupturing,
flips) under Verlet and Gear, newton on and off, one and several coefficient
sets.  They also check from the log which copy ran, so that on an x86-64-v3
CPU the comparison is not the baseline against itself; on a CPU without
x86-64-v3 the comparisons skip, saying so (``auto`` is the baseline copy there).
"""

from __future__ import annotations

import platform
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import correctness_decks as decks
from correctness_decks import Shear
from lammps_helpers import atom_array, global_scalar, global_vector, setup_commands, write_data
from test_correctness import NSTEPS, assert_meaningful, load, shear_stage
from test_forces import make_box, random_configuration, run_static, uniform_coeffs

MakeLmp = Callable[..., Any]

V3_FLAGS = {"avx", "avx2", "bmi1", "bmi2", "fma", "f16c", "movbe", "abm"}
"""CPU flags (``/proc/cpuinfo``) of x86-64-v3 (``abm`` is lzcnt)."""


def cpu_has_x86_64_v3() -> bool:
    """Whether this CPU has x86-64-v3, read independently of the plugin."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines()
                  if line.startswith("flags")), [])
    return V3_FLAGS <= set(flags)


AUTO_COPY = "x86-64-v3" if cpu_has_x86_64_v3() else "baseline"
"""The copy that ``auto`` must choose on this machine."""


def skip_without_x86_64_v3() -> None:
    """Skip a comparison of the two copies on a CPU that can run only the baseline one."""
    if not cpu_has_x86_64_v3():
        pytest.skip("this CPU has no x86-64-v3: auto runs the baseline copy, so comparing "
                    "it with the baseline would compare the baseline with itself")

MIXED_SHEAR = (("1", "1", 200.0, 1.0, 0.05), ("2", "2", 300.0, 1.2, 0.04))
"""Two coefficient sets (mixed geometrically for 1-2): the per-type-pair loop."""
MIXED_STATIC = {(1, 1): (1000.0, 1.0, 0.05), (2, 2): (1500.0, 1.2, 0.04)}
"""The same for the static packings (``setup_commands``)."""


def pair_notes(log: str) -> list[str]:
    """The pair style's log lines naming the loop it runs, in order (at least one)."""
    notes = [line for line in log.splitlines()
             if line.startswith("Pair style hertz/capillary: pair loop")]
    assert notes, "no pair-loop line in the log"
    return notes


def pair_note(log: str) -> str:
    """The last of :func:`pair_notes`: the loop that ran last."""
    return pair_notes(log)[-1]


def static_result(make_lmp: MakeLmp, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                  kernel: str, dim: int, exponent: float, coeffs: Any) -> dict[str, Any]:
    """Forces, energy and virial of ``run 0`` on a random packing with one copy."""
    monkeypatch.setenv("WETGRAN_KERNEL", kernel)
    rng = np.random.default_rng(500 + dim)
    box = make_box(dim, True)
    x, radius, types = random_configuration(rng, box, 30 if dim == 2 else 60)
    workdir = tmp_path / kernel
    workdir.mkdir()
    log = workdir / "log.lammps"
    lmp = run_static(lambda: make_lmp(log=str(log)), workdir, box, x, radius, types,
                     coeffs, exponent)
    out = {"f": atom_array(lmp, "f").copy(), "energy": global_scalar(lmp, "p"),
           "virial": global_vector(lmp, "pv").copy()}
    lmp.close()
    out["note"] = pair_note(log.read_text())
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("exponent", [0.5, 1.0, 1.5, 1.25])
@pytest.mark.parametrize("mixed", [False, True], ids=["one_set", "per_type"])
def test_static_copies_agree(make_lmp: MakeLmp, tmp_path: Path,
                             monkeypatch: pytest.MonkeyPatch, dim: int, exponent: float,
                             mixed: bool) -> None:
    """``run 0``: the baseline and the ``auto`` copy give the same forces, energy, virial.

    Skipped on a CPU without x86-64-v3: ``auto`` is the baseline copy there, and the
    comparison would be the baseline against itself."""
    skip_without_x86_64_v3()
    coeffs = MIXED_STATIC if mixed else uniform_coeffs(1000.0, 1.0, 0.05)
    base, auto = (static_result(make_lmp, tmp_path, monkeypatch, k, dim, exponent, coeffs)
                  for k in ("baseline", "auto"))
    assert base["note"].endswith("baseline copy")
    assert auto["note"].endswith(f"{AUTO_COPY} copy")
    sets = "coefficients per type pair" if mixed else "one coefficient set"
    assert f"{dim}d, {sets}" in auto["note"]
    assert np.count_nonzero(base["f"]) > 10
    np.testing.assert_array_equal(auto["f"], base["f"])
    assert auto["energy"] == base["energy"]
    np.testing.assert_array_equal(auto["virial"], base["virial"])


@pytest.mark.parametrize("integrator", ["nve", "nve/gear"])
@pytest.mark.parametrize("newton", [True, False], ids=["newton_on", "newton_off"])
@pytest.mark.parametrize("mixed", [False, True], ids=["one_set", "per_type"])
def test_sheared_copies_agree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              integrator: str, newton: bool, mixed: bool) -> None:
    """The sheared wet system: same trace and end state to the bit with either copy.

    Skipped on a CPU without x86-64-v3, as :func:`test_static_copies_agree`."""
    skip_without_x86_64_v3()
    p = Shear(integrator=integrator, newton=newton)
    if mixed:
        p = replace(p, coeffs=MIXED_SHEAR)
    runs = {}
    for kernel in ("baseline", "auto"):
        monkeypatch.setenv("WETGRAN_KERNEL", kernel)
        workdir = tmp_path / kernel
        decks.run([shear_stage(p, workdir, (NSTEPS,))], workdir)
        runs[kernel] = load(workdir)
    base, auto = runs["baseline"], runs["auto"]
    assert_meaningful(base)
    assert pair_note(base.log).endswith("baseline copy")
    assert pair_note(auto.log).endswith(f"{AUTO_COPY} copy")
    if integrator == "nve/gear":
        assert "baseline copy of the predictor-corrector loops" in base.log
        assert f"{AUTO_COPY} copy of the predictor-corrector loops" in auto.log
    for column, values in base.trace.items():
        np.testing.assert_array_equal(auto.trace[column], values, column)
    assert base.end is not None and auto.end is not None
    for column, values in base.end.items():
        np.testing.assert_array_equal(auto.end[column], values, column)


@pytest.mark.parametrize("value", ["avx512", "fast", "BASELINE"])
def test_unknown_kernel_is_refused(make_lmp: MakeLmp, tmp_path: Path,
                                   monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    """A value of ``WETGRAN_KERNEL`` that names no copy stops the run with the allowed ones."""
    monkeypatch.setenv("WETGRAN_KERNEL", value)
    box = make_box(2, False)
    x, radius, types = random_configuration(np.random.default_rng(3), box, 30)
    with pytest.raises(Exception, match=rf"WETGRAN_KERNEL = '{value}' is not a kernel; "
                                        "allowed: auto, baseline, x86-64-v3"):
        run_static(make_lmp, tmp_path, box, x, radius, types,
                   uniform_coeffs(1000.0, 1.0, 0.05), 1.5)




def test_fix_adapt_chooses_the_loop_again(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """``fix adapt`` making the coefficients differ mid-run leaves the one-set loop.

    Run A starts with one coefficient set (the loop without type lookups) and
    ``fix adapt`` raises C of the 2-2 pairs from the first step on; run B has
    that C from the start.  The forces after one step (no integrator: the atoms
    do not move) must be the same to the bit, which needs the pair style to
    mix the coefficients again and to choose the per-type-pair loop; run C
    keeps the first C, to show that the change matters.
    """
    box = make_box(2, True)
    x, radius, types = random_configuration(np.random.default_rng(11), box, 40)
    assert {1, 2} <= set(types.tolist())
    c_new = 1700.0
    forces = {}
    for case in ("adapt", "fixed", "unchanged"):
        workdir = tmp_path / case
        workdir.mkdir()
        log = workdir / "log.lammps"
        data = write_data(workdir / "conf.data", box, x, radius, types, 2)
        coeffs = uniform_coeffs(1000.0, 1.0, 0.05)
        if case == "fixed":
            coeffs[(2, 2)] = (c_new, 1.0, 0.05)
        lmp = make_lmp(log=str(log))
        lmp.commands_string(setup_commands(data, 2, coeffs, 1.5))
        if case == "adapt":
            lmp.command(f'variable c22 equal "ternary(step > 0, {c_new!r}, 1000.0)"')
            lmp.command("fix ad all adapt 1 pair hertz/capillary C 2 2 v_c22 reset no")
        # run 1 in every case: the ghost positions of step 1 (forward comm)
        # can differ in the last bit from those of the setup (borders)
        lmp.command("run 1")
        forces[case] = atom_array(lmp, "f").copy()
        lmp.close()
        notes = pair_notes(log.read_text())
        if case == "adapt":
            assert "one coefficient set" in notes[0]
        if case != "unchanged":
            assert "coefficients per type pair" in notes[-1]
    # the change of C matters: some 2-2 pairs overlap
    assert not np.array_equal(forces["fixed"], forces["unchanged"])
    np.testing.assert_array_equal(forces["adapt"], forces["fixed"])



def test_fix_adapt_of_the_exponent(make_lmp: MakeLmp, tmp_path: Path) -> None:
    """``fix adapt`` of the exponent mid-run takes the new force law's path.

    As above, with the global ``exponent``: 3/2 at the start, 1 (the linear
    path) from the first step on, against a run with exponent 1 throughout.
    """
    box = make_box(2, True)
    x, radius, types = random_configuration(np.random.default_rng(12), box, 40)
    coeffs = uniform_coeffs(1000.0, 1.0, 0.05)
    forces = {}
    for case, exponent in (("adapt", 1.5), ("fixed", 1.0), ("unchanged", 1.5)):
        workdir = tmp_path / case
        workdir.mkdir()
        log = workdir / "log.lammps"
        data = write_data(workdir / "conf.data", box, x, radius, types, 2)
        lmp = make_lmp(log=str(log))
        lmp.commands_string(setup_commands(data, 2, coeffs, exponent))
        if case == "adapt":
            lmp.command('variable n equal "ternary(step > 0, 1.0, 1.5)"')
            lmp.command("fix ad all adapt 1 pair hertz/capillary exponent * * v_n reset no")
        # run 1 in every case: the ghost positions of step 1 (forward comm)
        # can differ in the last bit from those of the setup (borders)
        lmp.command("run 1")
        forces[case] = atom_array(lmp, "f").copy()
        lmp.close()
        if case == "adapt":
            notes = pair_notes(log.read_text())
            assert "for exponent 1.5," in notes[0]
            assert "for exponent 1," in notes[-1]
    assert not np.array_equal(forces["fixed"], forces["unchanged"])
    np.testing.assert_array_equal(forces["adapt"], forces["fixed"])


POSITIVE_PART_PROGRAM = r"""
#include "kernel_isa.h"
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

// std::max(x, 0.0) and Wetgran::positive_part(x), bit for bit
static int check(double x)
{
  const double a = std::max(x, 0.0), b = Wetgran::positive_part(x);
  if (std::memcmp(&a, &b, sizeof a) != 0) {
    std::printf("differ at %a: %a against %a\n", x, a, b);
    return 1;
  }
  return 0;
}

int main()
{
  const double inf = std::numeric_limits<double>::infinity();
  const double values[] = {0.0, -0.0, 1.0, -1.0, 1e-310, -1e-310, 1e300, -1e300, inf, -inf,
                           std::numeric_limits<double>::quiet_NaN(),
                           -std::numeric_limits<double>::quiet_NaN(),
                           std::numeric_limits<double>::denorm_min(),
                           -std::numeric_limits<double>::denorm_min()};
  int bad = 0;
  for (const double x : values) bad += check(x);
  std::printf("checked %d values, %d differ\n", (int) (sizeof values / sizeof values[0]), bad);
  return bad != 0;
}
"""


@pytest.mark.parametrize("flags", [[], ["-march=x86-64-v3"]], ids=["baseline", "x86-64-v3"])
def test_positive_part_is_std_max(tmp_path: Path, flags: list[str]) -> None:
    """The pair loop's max(x, 0) (one maxsd) gives std::max's bits for every input.

    Compiled with the plugin's flags that matter (-O2, -ffp-contract=off), for
    the baseline and the x86-64-v3 instruction set, and run: signed zeros,
    NaN of both signs, infinities and subnormals included.
    """
    compiler = shutil.which("c++") or shutil.which("g++")
    assert compiler, "no C++ compiler on PATH (the plugin is built with one)"
    if flags and platform.machine() != "x86_64":
        pytest.skip("x86-64-v3 exists only on x86-64")
    source = tmp_path / "positive_part.cpp"
    source.write_text(POSITIVE_PART_PROGRAM)
    exe = tmp_path / "positive_part"
    include = Path(__file__).resolve().parents[2] / "lammps_plugin"
    subprocess.run([compiler, "-std=c++17", "-O2", "-ffp-contract=off", *flags,
                    f"-I{include}", str(source), "-o", str(exe)], check=True)
    if flags and not cpu_has_x86_64_v3():
        pytest.skip("compiled for x86-64-v3, but this CPU cannot run it")
    out = subprocess.run([str(exe)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout
    assert "checked 14 values, 0 differ" in out.stdout


@pytest.mark.parametrize(("param", "value", "message"), [
    ("C 2 2", "-5.0", r"fix adapt set types 2 2 to values out of range \(change the fix "
                      r"adapt variable\): hardness C = -5 is out of range; it must be >= 0"),
    ("eps 1 1", "-0.01", r"fix adapt set types 1 1 to values out of range \(change the fix "
                         r"adapt variable\): rupture energy eps = -0.01 is out of range; it "
                         r"must be >= 0"),
    ("exponent * *", "0.0", r"fix adapt set exponent n = 0, out of range; it must be > 0"),
])
def test_fix_adapt_out_of_range_is_refused(make_lmp: MakeLmp, tmp_path: Path, param: str,
                                           value: str, message: str) -> None:
    """A value that ``pair_coeff`` or ``pair_style`` would refuse stops a fix adapt run."""
    box = make_box(2, True)
    x, radius, types = random_configuration(np.random.default_rng(13), box, 40)
    data = write_data(tmp_path / "conf.data", box, x, radius, types, 2)
    lmp = make_lmp()
    lmp.commands_string(setup_commands(data, 2, uniform_coeffs(1000.0, 1.0, 0.05), 1.5))
    lmp.command(f"variable bad equal {value}")
    lmp.command(f"fix ad all adapt 1 pair hertz/capillary {param} v_bad reset no")
    with pytest.raises(Exception, match=message):
        lmp.command("run 1")

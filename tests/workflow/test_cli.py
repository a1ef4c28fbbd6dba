"""The wetgran command: help, JSON output, decks and one-line errors."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tiny_setup import TINY_CLI
from wetgran.cli import main
from wetgran.storage import ResultsFile


def _run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "wetgran.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("command", ["measure", "sweep", "report", "export", "deck"])
def test_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: wetgran" in capsys.readouterr().out


BAD = [
    (["measure", "--phi", "0.9", "--eps", "0.01"], r"phi = 0\.9 is outside \(0, 0\.84\)"),
    (["measure", "--phi", "0", "--eps", "0.01"], r"phi = 0\.0 is outside"),
    (["measure", "--phi", "0.8", "--eps", "-0.1"], r"eps = -0\.1 is outside \[0, inf\)"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--rates", "0.01,0.1"],
     r"not strictly decreasing"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--rates", "0.1,0"], r"rates\[1\] = 0\.0"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--rates", "fast"], r"not a list of numbers"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--length", "3"],
     r"length = 3\.0 is outside \[4\.71, inf\).*cutoff"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--preset", "slow"], r"invalid choice"),
    (["report", "missing.h5"], r"'missing\.h5' does not exist"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--integrator", "rk4"],
     r"argument --integrator: invalid choice: 'rk4' \(choose from '?verlet'?, '?gear'?\)"),
    (["measure", "--phi", "0.8", "--eps", "0.01", "--dt-rate", "-1"],
     r"dt_rate = -1\.0 is outside \[0, inf\).*--dt-rate 0\.005"),
    (["deck", "--phi", "0.8", "--eps", "0.01", "--length", "6", "--data", "p.data",
      "--dt-rate", "0.01"], r"dt_rate = 0\.01 is not supported by 'wetgran deck'.*measure"),
    (["measure", "--phi", "0.58", "--eps", "0.01", "--dimension", "4"],
     r"dimension = 4 is not one of 2, 3: .*--dimension 3$"),
    (["measure", "--phi", "0.645", "--eps", "0.01", "--dimension", "3"],
     r"phi = 0\.645 is outside \(0, 0\.64\) for dimension = 3: .*jamming fraction 0\.64 .*"
     r"--phi 0\.58$"),
    (["measure", "--phi", "0.58", "--eps", "0.01", "--dimension", "3", "--friction", "0.5",
      "--target-error", "0.05"],
     r"no error model of scene 3d_mu0\.5 \(dimension 3, friction 0\.5, restitution 1\) is "
     r"shipped with wetgran \(it ships those of scenes 2d, 3d[^)]*\): the target mode needs "
     r"an error model of scene 3d_mu0\.5; run 'wetgran calibrate --dimension 3 --friction 0\.5 "
     r"--phi P --eps E --save-error-model FILE' at your points, then give --error-model FILE$"),
]


HELP_GROUPS = ("state point", "protocol (the shear-rate ladder)", "contact model",
               "integration", "run guards", "target mode", "execution", "output")
"""The option groups of ``wetgran measure --help``, in order."""


@pytest.mark.parametrize("command", ["measure", "sweep"])
def test_help_is_grouped(command: str) -> None:
    """Every option of ``measure`` and ``sweep`` but help (and sweep's --config) is in a
    named group, and the groups come in the order of the pipeline."""
    from wetgran.options import build_parser  # noqa: PLC0415

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    parser = sub.choices[command]
    titles = [g.title for g in parser._action_groups]
    named = [t for t in titles if t in HELP_GROUPS]
    assert named == list(HELP_GROUPS)
    loose = [a.dest for g in parser._action_groups if g.title not in HELP_GROUPS
             for a in g._group_actions]
    assert sorted(loose) == (["config", "help"] if command == "sweep" else ["help"])


@pytest.mark.parametrize(("args", "message"), BAD)
def test_bad_input_one_line(args: list[str], message: str, tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "wetgran.cli", *args], capture_output=True,
                         text=True, cwd=tmp_path, timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert re.search(message, lines[0]), lines[0]


def test_invalid_integrator_in_config(tmp_path: Path) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text('phi = [0.8]\neps = [0.01]\nintegrator = "rk4"\n')
    res = _run("sweep", "--config", str(cfg), timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert "integrator = 'rk4' is not one of 'verlet', 'gear'" in lines[0]
    assert "--integrator gear" in lines[0]


def test_unknown_config_key(tmp_path: Path) -> None:
    cfg = tmp_path / "sweep.toml"
    cfg.write_text('phi = [0.8]\neps = [0.01]\nshear = 3\n')
    res = _run("sweep", "--config", str(cfg), timeout=60)
    assert res.returncode == 2
    assert "unknown config key(s) shear" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(("name", "text", "message"), [
    ("sweep.yaml", "phi: [0.8]\n",
     r"--config '.*sweep\.yaml' has the extension '\.yaml', which is not an accepted format; "
     r"accepted: TOML \(\.toml\) or JSON \(\.json\)"),
    ("sweep", "phi = [0.8]\n", r"has the extension '', which is not an accepted format"),
    ("sweep.toml", "phi = [0.8\n", r"config file '.*sweep\.toml' is not valid TOML: "),
    ("sweep.json", "{phi: 0.8}", r"config file '.*sweep\.json' is not valid JSON: "),
    ("sweep.json", "[0.8]", r"must hold a table of options, not list"),
])
def test_bad_config_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str,
                         text: str, message: str) -> None:
    import re

    cfg = tmp_path / name
    cfg.write_text(text)
    assert main(["sweep", "--config", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err


def test_config_extension_is_case_insensitive(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "sweep.TOML"
    cfg.write_text("phi = [0.9]\neps = [0.01]\n")  # parsed as TOML: phi is then rejected
    assert main(["sweep", "--config", str(cfg), "--quiet"]) == 2
    assert "phi = 0.9 is outside (0, 0.84)" in capsys.readouterr().err


@pytest.mark.parametrize("content", [b"", b"not an hdf5 file at all"])
def test_corrupt_results_file(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_bytes(content)
    res = _run("report", str(bad), timeout=60)
    assert res.returncode == 2
    assert "bad.h5" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_measure_with_gear(tmp_path: Path) -> None:
    """``--integrator gear`` runs the ladder with fix nve/gear and stores the choice."""
    from wetgran.storage import ResultsFile

    out = tmp_path / "g.h5"
    res = _run("measure", "--phi", "0.8", "--eps", "0.01", "--out", str(out), "--json",
               "--integrator", "gear", *TINY_CLI)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["rates"] == [0.1, 0.05, 0.02]
    rf = ResultsFile(out)
    (run_id,) = rf.finished_runs()
    assert rf.read_run(run_id)["params"]["integration"]["integrator"] == "gear"


def test_measure_json(tmp_path: Path) -> None:
    """``measure --json`` prints the measurement that is stored, with Eqs. 1 and 2 applied.

    One seed: the per-rate T_G, bridges per particle and rupture rate must be
    those of the run stored in the results file (whose parameters are the
    command's); the principal stresses must follow from the offsets by Eq. 1
    and sigma_y from them by Eq. 2; the flags must start with the fits' flags.
    There is one energy-balance entry per rate, no lock file is left, and the
    text output of the resumed measurement names the balance.
    """
    out = tmp_path / "m.h5"
    res = _run("measure", "--phi", "0.8", "--eps", "0.01", "--out", str(out), "--json", *TINY_CLI)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert (data["phi"], data["eps"], data["length"]) == (0.8, 0.01, 6.0)
    assert data["rates"] == [0.1, 0.05, 0.02] and data["seeds"] == [1]

    rf = ResultsFile(out)
    assert rf.finished_runs() == set(data["run_ids"])
    run = rf.read_run(data["run_ids"][0])
    params = run["params"]
    assert (params["system"]["phi"], params["system"]["length"], params["system"]["seed"]) == (
        0.8, 6.0, 1)
    assert (params["model"]["eps"], params["model"]["C"], params["integration"]["dt"]) == (
        0.01, 300.0, 0.001)
    summary = run["data"]["summary"]
    assert data["n_atoms"] == run["data"]["n_atoms"]
    assert data["phi_realised"] == run["data"]["phi_realised"]
    np.testing.assert_allclose(data["T_G"], summary["T_G"], rtol=1e-12)
    np.testing.assert_allclose(data["bridges_per_particle"], 0.5 * summary["z_bridge"], rtol=1e-12)
    np.testing.assert_allclose(data["rupture_rate"], summary["rupture_rate"], rtol=1e-12)

    sxx, syy, sxy = (data["offsets"][c]["value"] for c in ("Sxx", "Syy", "Sxy"))
    radius = math.hypot(0.5 * (sxx - syy), sxy)  # Eq. 1
    s1, s2 = data["principal"]["sigma1"], data["principal"]["sigma2"]
    assert (s1, s2) == pytest.approx((0.5 * (sxx + syy) + radius, 0.5 * (sxx + syy) - radius),
                                     rel=1e-12)
    assert data["sigma_y"] == pytest.approx(math.sqrt(s1**2 + s2**2 - s1 * s2), rel=1e-12)  # Eq. 2
    assert data["sigma_y_err"] > 0.0
    assert all(data["offsets"][c]["error"] > 0.0 for c in ("Sxx", "Syy", "Sxy"))
    fit_flags = [f"{c}:{flag}" for c, fit in data["fits"].items() for flag in fit["flags"]]
    assert data["flags"][: len(fit_flags)] == fit_flags  # then the measurement's own flags
    # one energy-balance entry per rate
    assert [e["rate"] for e in data["energy_balance"]] == data["rates"]
    for entry in data["energy_balance"]:
        assert {"rate", "ratio", "error", "n_seeds"} <= set(entry)
        assert entry["n_seeds"] == 1 and 0.5 < entry["ratio"] < 1.5 and entry["error"] > 0
    assert out.exists()
    assert not out.with_name(out.name + ".lock").exists()  # no lock file left behind
    # the text output of the same measurement (resumed: nothing reruns) names the balance
    text = _run("measure", "--phi", "0.8", "--eps", "0.01", "--out", str(out), *TINY_CLI)
    assert text.returncode == 0, text.stderr
    line = next(x for x in text.stdout.splitlines() if x.startswith("energy balance"))
    assert line.count(" at ") == 3 and line.endswith("at 0.02")


@pytest.mark.parametrize(("integrator", "style"),
                         [(None, "nve"), ("verlet", "nve"), ("gear", "nve/gear")])
def test_deck_runs_with_lmp(tmp_path: Path, integrator: str | None, style: str) -> None:
    """The printed deck runs as it is with the wheel's lmp (plugin auto-loaded).

    ``--integrator`` selects the fix of ``shear_setup.lmp`` (default: Verlet)
    and is part of the run id printed in the deck's first line.
    """
    choice = [] if integrator is None else ["--integrator", integrator]
    res = _run("deck", "--phi", "0.8", "--eps", "0.01", "--data", str(tmp_path / "p.data"),
               "--length", "6", "--rates", "0.1,0.05", "--strain-per-rate", "0.05",
               "--sample-every", "10", "--transient-strain", "0.01", *choice, timeout=60)
    assert res.returncode == 0, res.stderr
    params = json.loads(res.stdout.splitlines()[0].split(": ", 1)[1])
    assert params["integration"]["integrator"] == (integrator or "verlet")
    deck = tmp_path / "run.lmp"
    deck.write_text(res.stdout)
    lmp = Path(sys.executable).with_name("lmp")
    ran = subprocess.run([str(lmp), "-in", str(deck), "-log", "none", "-echo", "screen"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert ran.returncode == 0, ran.stdout[-2000:] + ran.stderr
    series = sorted(tmp_path.glob("series_*.dat"))
    assert len(series) == 2
    assert not re.search(r"^ERROR", ran.stdout, re.MULTILINE)
    # the echo shows the line before and after variable substitution
    fixes = re.findall(r"^fix\s+integrate all ([^$\s]+)$", ran.stdout, re.MULTILINE)
    assert fixes == [style], fixes


def test_deck_rejects_unknown_integrator(tmp_path: Path) -> None:
    """``lmp -var integrator rk4`` on a printed deck stops with a LAMMPS error naming it."""
    res = _run("deck", "--phi", "0.8", "--eps", "0.01", "--data", str(tmp_path / "p.data"),
               "--length", "6", "--rates", "0.1", "--strain-per-rate", "0.05",
               "--sample-every", "10", "--transient-strain", "0.01", timeout=60)
    assert res.returncode == 0, res.stderr
    deck = tmp_path / "run.lmp"
    deck.write_text(res.stdout)
    lmp = Path(sys.executable).with_name("lmp")
    ran = subprocess.run([str(lmp), "-in", str(deck), "-log", "none", "-var", "integrator",
                          "rk4"], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert ran.returncode != 0
    assert "ERROR: integrator = rk4 is neither verlet nor gear" in ran.stdout
    assert re.search(r"ERROR: Unrecognized fix style 'integrator_rk4_is_neither_verlet_nor_gear'",
                     ran.stdout + ran.stderr)
    assert not list(tmp_path.glob("series_*.dat"))

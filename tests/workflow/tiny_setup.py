"""A tiny but real measurement set-up, shared by the workflow tests."""

import subprocess
import sys
from pathlib import Path

from wetgran.params import IntegrationParams, LadderParams, ModelParams

TINY_LADDER = LadderParams(rates=(0.1, 0.05, 0.02), strain_per_rate=0.4, sample_every=10,
                           transient_strain=0.1)
TINY_MODEL = ModelParams(C=300.0)
TINY_INTEGRATION = IntegrationParams(dt=1e-3)
TINY_CLI = ["--length", "6", "--rates", "0.1,0.05,0.02", "--strain-per-rate", "0.4",
            "--sample-every", "10", "--transient-strain", "0.1", "--C", "300", "--dt", "0.001",
            "--dump-frames", "5", "--quiet"]


def run_deck(deck_text: str, workdir: Path) -> subprocess.CompletedProcess[str]:
    """Run a deck printed by ``wetgran deck`` with the wheel's ``lmp`` in ``workdir``."""
    deck = workdir / "run.lmp"
    deck.write_text(deck_text)
    lmp = Path(sys.executable).with_name("lmp")
    return subprocess.run([str(lmp), "-in", str(deck), "-log", "none"], capture_output=True,
                          text=True, cwd=workdir, timeout=120)

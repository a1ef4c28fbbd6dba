"""The ``wetgran`` command with a record of every run it computes.

``python logged_cli.py LOG ARGS...`` runs ``wetgran ARGS...`` (the same
:func:`wetgran.cli.main`, real LAMMPS) and appends the run id of every call of
:func:`wetgran.orchestrate.executor.execute_run` to the file ``LOG``, one line each, in the
process that computes it (the workers of ``--jobs`` included: they are forked
from this process and run the same wrapper).  A test reads ``LOG`` to tell which
runs were computed, not only which were stored.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import wetgran.orchestrate.executor as wm
from wetgran.cli import main
from wetgran.params import RunParams

_real = wm.execute_run


def execute_run(params_dict: dict[str, Any], *args: Any, **kwargs: Any) -> dict[str, Any]:
    """:func:`wetgran.orchestrate.executor.execute_run`, after appending the run id to the log."""
    assert LOG is not None
    with LOG.open("a") as f:
        f.write(RunParams.from_dict(params_dict).run_id + "\n")
    return _real(params_dict, *args, **kwargs)


# pickled by reference as wetgran.orchestrate.executor.execute_run (the pool's workers find
# this one)
execute_run.__module__ = "wetgran.orchestrate.executor"
execute_run.__qualname__ = "execute_run"

LOG: Path | None = None
"""The log file (the first argument)."""

if __name__ == "__main__":
    LOG = Path(sys.argv[1])
    wm.execute_run = execute_run
    sys.exit(main(sys.argv[2:]))

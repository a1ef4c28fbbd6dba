"""The small helpers of the phase-diagram document shared by its modules.

The format name and version, the JSON-ready copy of a value (numpy to Python, NaN to
null), a stored number as float (null to NaN) and a measurement attribute stored as
JSON text.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "clean",
    "document_path",
    "json_field",
    "number",
]

FORMAT = "wetgran-phase-diagram"
FORMAT_VERSION = 1


# --------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------


def clean(obj: Any) -> Any:
    """JSON-ready copy: numpy to Python, NaN and infinities to None."""
    if isinstance(obj, Mapping):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return clean(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def number(value: Any) -> float:
    """A stored number as float; None (JSON null) becomes NaN."""
    return math.nan if value is None else float(value)


def json_field(value: Any) -> Any:
    """A measurement attribute stored as JSON text (``run_ids``, ``flags``, ...)."""
    if isinstance(value, str):
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return [part for part in value.split(",") if part]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def document_path(path: str | os.PathLike[str]) -> str:
    """How a document names a file it was made from, without the machine's directories.

    A relative path as given; an absolute one relative to the working directory when
    the file lies below it, else by its name alone.
    """
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    try:
        return p.relative_to(Path.cwd()).as_posix()
    except ValueError:
        return p.name

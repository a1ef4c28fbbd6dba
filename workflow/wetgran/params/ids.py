"""The stable id of a parameter dict: canonical JSON hashed with sha256."""

import hashlib
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["ID_LENGTH", "canonical_json", "stable_id"]

ID_LENGTH = 16
"""Number of hex characters of the sha256 digest kept in a run id."""


def canonical_json(obj: Any) -> str:
    """Serialise ``obj`` as canonical JSON, the input of :func:`stable_id`.

    Parameters
    ----------
    obj
        JSON-compatible data (dicts with string keys, lists/tuples, str, int,
        float, bool, None).

    Returns
    -------
    str
        JSON with sorted keys, no whitespace, ASCII only; floats are rendered by
        ``repr`` (Python's ``json`` uses ``float.__repr__``).

    Raises
    ------
    ValueError
        If ``obj`` contains NaN or infinity.
    TypeError
        If ``obj`` contains a value that is not JSON serialisable.
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def stable_id(params: Mapping[str, Any]) -> str:
    """Return the stable id of a parameter dict.

    Parameters
    ----------
    params
        Nested JSON-compatible parameter dict, e.g. :meth:`RunParams.to_dict`.

    Returns
    -------
    str
        The first :data:`ID_LENGTH` hex characters of the sha256 digest of
        :func:`canonical_json` of ``params``.
    """
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()[:ID_LENGTH]


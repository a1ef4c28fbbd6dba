"""The validation machinery of the parameter sections.

:func:`param` declares a dataclass field with its allowed range and help texts,
:func:`coerce` and :func:`check_field` convert and check a value, :func:`field_error`
builds the one-line error naming the parameter, the value, the allowed range and the
fix, and :class:`Section` is the base of every section (coercion, validation, dict
conversion).
"""

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any, ClassVar, Self

from ..option_table import field_flag

__all__ = ["Section", "ceil_close", "check_field", "coerce", "field_error", "field_of", "param"]


def param(default: Any = MISSING, *, why: str, example: str, lo: float | None = None,
          hi: float | None = None, lo_open: bool = True, hi_open: bool = True,
          choices: tuple[Any, ...] | None = None) -> Any:
    """Declare a dataclass field with its allowed range and help texts.

    Parameters
    ----------
    default
        Default value (none: the parameter is required).
    why
        Explanation shown in error messages.
    example
        Valid value suggested in error messages (``--name example``).
    lo, hi
        Bounds of the allowed interval (None: unbounded); for tuples they apply
        to every element.
    lo_open, hi_open
        Whether the bounds are excluded.
    choices
        Allowed values (instead of an interval).
    """
    meta = {"why": why, "example": example, "lo": lo, "hi": hi, "lo_open": lo_open,
            "hi_open": hi_open, "choices": choices}
    return field(default=default, metadata=meta)


def _suggestion(name: str, example: str) -> str:
    """``--flag example`` with the option that sets field ``name`` (the table of
    :mod:`wetgran.option_table`), else ``name=example`` (no option sets it)."""
    flag = field_flag(name)
    return f"{name}={example}" if flag is None else f"{flag} {example}"


def field_error(f: Field, label: str, value: Any, problem: str, example: str | None = None,
                why: str | None = None) -> ValueError:
    """Build the one-line error ``label = value problem: why; choose e.g. --flag example``.

    ``why`` and ``example`` default to the field's metadata; ``--flag`` is the option
    that sets the field, ``name=example`` for a field no option sets.
    """
    example = f.metadata["example"] if example is None else example
    why = f.metadata["why"] if why is None else why
    return ValueError(f"{label} = {value!r} {problem}: {why}; "
                      f"choose e.g. {_suggestion(f.name, example)}")


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _interval(meta: Mapping[str, Any]) -> str:
    lo = "-inf" if meta["lo"] is None else _number(meta["lo"])
    hi = "inf" if meta["hi"] is None else _number(meta["hi"])
    return f"{'(' if meta['lo_open'] else '['}{lo}, {hi}{')' if meta['hi_open'] else ']'}"


def _in_interval(value: float, meta: Mapping[str, Any]) -> bool:
    lo, hi = meta["lo"], meta["hi"]
    above = lo is None or (value > lo if meta["lo_open"] else value >= lo)
    below = hi is None or (value < hi if meta["hi_open"] else value <= hi)
    return above and below


def _as_float(f: Field, label: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise field_error(f, label, value, "is not a number")
    result = float(value)
    if not math.isfinite(result):
        raise field_error(f, label, result, "is not a finite number")
    return result


def _as_int(f: Field, label: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise field_error(f, label, value, "is not an integer")
    return int(value)


def _as_float_tuple(f: Field, value: Any) -> tuple[float, ...]:
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
        raise field_error(f, f.name, value, "is not a sequence of numbers")
    return tuple(_as_float(f, f"{f.name}[{i}]", v) for i, v in enumerate(value))


def coerce(f: Field, value: Any) -> Any:
    """Convert ``value`` to the declared type of field ``f`` (or raise ValueError)."""
    if f.type is float:
        return _as_float(f, f.name, value)
    if f.type is int:
        return _as_int(f, f.name, value)
    if f.type is str:
        if not isinstance(value, str):
            raise field_error(f, f.name, value, "is not a string")
        return value
    if f.type == tuple[float, ...]:
        return _as_float_tuple(f, value)
    if f.type == tuple[float, ...] | float:
        if isinstance(value, numbers.Number):
            return _as_float(f, f.name, value)
        return _as_float_tuple(f, value)
    raise TypeError(f"field {f.name!r} has unsupported type {f.type!r}")


def check_field(f: Field, value: Any) -> None:
    """Check ``value`` (every element of a tuple) against the range of field ``f``."""
    meta = f.metadata
    items = ((f"{f.name}[{i}]", v) for i, v in enumerate(value)) if isinstance(value, tuple) \
        else [(f.name, value)]
    for label, v in items:
        if meta["choices"] is not None:
            if v not in meta["choices"]:
                allowed = ", ".join(repr(c) for c in meta["choices"])
                raise field_error(f, label, v, f"is not one of {allowed}")
        elif not _in_interval(v, meta):
            raise field_error(f, label, v, f"is outside {_interval(meta)}")


def field_of(cls: type, name: str) -> Field:
    return cls.__dataclass_fields__[name]


def ceil_close(x: float) -> int:
    """Round up, but treat values within 1e-9 (relative) of an integer as that integer."""
    nearest = round(x)
    return nearest if math.isclose(x, nearest, rel_tol=1e-9, abs_tol=1e-12) else math.ceil(x)



@dataclass(frozen=True)
class Section:
    """Base of the parameter sections: coercion, validation and dict conversion."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, coerce(f, getattr(self, f.name)))
        self._normalize()
        self.validate()

    def _normalize(self) -> None:
        """Hook: bring coerced values into canonical form (before validation)."""

    def validate(self) -> None:
        """Check every value against its allowed range.

        Raises
        ------
        ValueError
            One-line message naming the parameter, the value, the allowed range
            and a suggested fix.
        """
        for f in fields(self):
            check_field(f, getattr(self, f.name))
        self._validate_relations()

    def _validate_relations(self) -> None:
        """Hook: checks that involve several fields."""

    def to_dict(self) -> dict[str, Any]:
        """Return the section as a plain JSON-compatible dict (tuples become lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        """Build the section from a dict; missing optional keys take their defaults.

        Raises
        ------
        ValueError
            For unknown or missing keys, or invalid values.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"section {cls.SECTION!r} is {data!r}, not a mapping of "
                             "parameter names to values")
        names = [f.name for f in fields(cls)]
        unknown = [key for key in data if key not in names]
        if unknown:
            raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(k) for k in unknown)} in section "
                             f"{cls.SECTION!r}; allowed: {', '.join(names)}")
        required = [f.name for f in fields(cls)
                    if f.default is MISSING and f.default_factory is MISSING]
        missing = [name for name in required if name not in data]
        if missing:
            raise ValueError(f"missing parameter{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(repr(k) for k in missing)} in section "
                             f"{cls.SECTION!r}; required: {', '.join(required)}")
        return cls(**data)

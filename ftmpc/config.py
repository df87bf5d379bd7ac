"""Building frozen configuration dataclasses from plain mappings (TOML, JSON, CLI).

Every configuration in ftmpc is a frozen dataclass validated in ``__post_init__``. This
module adds what dataclasses do not do: reject unknown keys by name
(:func:`from_mapping`), and one validator of numbers for every ``__post_init__``
(:func:`check_number`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from ftmpc.errors import ConfigError

T = TypeVar("T")


def from_mapping(cls: type[T], data: Mapping[str, Any], *, where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, rejecting keys ``cls`` does not have.

    Args:
        cls: a dataclass type.
        data: field name -> value.
        where: context for the error message (e.g. a TOML table name).

    Raises:
        ConfigError: naming the unknown keys and the allowed ones, or wrapping the
            dataclass's own validation error.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    label = where or cls.__name__
    if unknown:
        raise ConfigError(
            f"{label}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(sorted(names))}"
        )
    try:
        return cls(**dict(data))
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{label}: {exc}") from exc


def to_mapping(obj: Any) -> dict[str, Any]:
    """A dataclass instance as a plain dict (inverse of :func:`from_mapping`)."""
    return dataclasses.asdict(obj)


def check_number(
    value: Any,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
    finite: bool = True,
) -> Any:
    """The one number validator: ``value`` as a float (or int), or a ConfigError naming it.

    Args:
        value: what was given (a bool is not a number).
        name: how the error names it, e.g. ``"[campaign] duration_s"``.
        low, high: bounds (None: none); ``low_open``/``high_open`` exclude them.
        integer: require an integer (returned as int).
        finite: refuse inf and NaN (NaN is always refused).

    Raises:
        ConfigError: ``"<name> must be <what>, got <value>"``.
    """
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    parts = ["an integer" if integer else ("a finite number" if finite else "a number")]
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    what = " ".join(parts[:1]) + (" " + " and ".join(parts[1:]) if parts[1:] else "")
    ok = isinstance(value, kinds) and not isinstance(value, bool | np.bool_)
    if ok:
        x = float(value)
        ok = not math.isnan(x) and (math.isfinite(x) or not finite)
        if ok and low is not None:
            ok = x > low if low_open else x >= low
        if ok and high is not None:
            ok = x < high if high_open else x <= high
    if not ok:
        raise ConfigError(f"{name} must be {what}, got {value!r}")
    return int(value) if integer else float(value)

"""Building frozen configuration dataclasses from plain mappings (TOML, JSON, CLI).

Every configuration in ftmpc is a frozen dataclass validated in ``__post_init__``. This
module adds the one thing dataclasses do not do: reject unknown keys by name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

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
            f"{label}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(names))}"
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

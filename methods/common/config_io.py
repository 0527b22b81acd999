"""Nested frozen-dataclass configs to plain dicts and back, for every method's checkpoints.

`to_dict` gives JSON-ready nested dicts (what a checkpoint stores); `from_dict` rebuilds the
dataclasses from the field annotations, so a method's config needs no hand-written parser:
nested dataclass fields are rebuilt, lists become tuples where a tuple is annotated (torch and
JSON round trips turn tuples into lists), fields absent from the dict keep their defaults, and
an unknown field is an error (a checkpoint of another config must not load silently).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

__all__ = ["SerialisableConfig", "config_to_dict", "config_from_dict"]

C = TypeVar("C")


def config_to_dict(config: Any) -> dict[str, Any]:
    """A dataclass instance as a nested dict of plain values."""
    return dataclasses.asdict(config)


def _as_tuples(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_as_tuples(v) for v in value)
    return value


def _coerce(hint: Any, value: Any) -> Any:
    """`value` rebuilt as the annotation `hint` says (dataclass, tuple, optional of either)."""
    if value is None:
        return None
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return config_from_dict(hint, value)
    origin = typing.get_origin(hint)
    if origin is tuple:
        return _as_tuples(value)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(hint):
            if arg is not type(None):
                return _coerce(arg, value)
    return value


def config_from_dict(cls: type[C], data: dict[str, Any]) -> C:
    """Rebuild the dataclass `cls` from `config_to_dict` output.

    Raises:
        ValueError: `data` is not a dict, or names a field `cls` does not have.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{cls.__name__} config must be a dict, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{cls.__name__} has no field(s) {', '.join(unknown)}")
    hints = typing.get_type_hints(cls)
    return cls(**{k: _coerce(hints[k], v) for k, v in data.items()})


class SerialisableConfig:
    """Mixin for a frozen dataclass config: `to_dict()` and `from_dict(data)`."""

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (what checkpoints store)."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls: type[C], data: dict[str, Any]) -> C:
        """Inverse of `to_dict` (lists are accepted where tuples are expected)."""
        return config_from_dict(cls, data)

    def with_changes(self: C, **changes: Any) -> C:
        """Copy with settings of its parts (its dataclass-valued fields) replaced by name, e.g.
        `config.with_changes(frame="none", fit_steps=5)`; a name must belong to exactly one part."""
        parts = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)  # type: ignore[arg-type]
                 if dataclasses.is_dataclass(getattr(self, f.name))}  # fmt: skip
        for key, value in changes.items():
            owners = [name for name, part in parts.items() if key in part.__dataclass_fields__]
            if len(owners) != 1:
                raise ValueError(f"{type(self).__name__}: setting {key!r} is in {len(owners)} parts, not one")
            parts[owners[0]] = dataclasses.replace(parts[owners[0]], **{key: value})
        return dataclasses.replace(self, **parts)  # type: ignore[type-var]

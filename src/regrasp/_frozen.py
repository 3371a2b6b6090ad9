"""Immutable containers for specs and results: read-only arrays, a frozen mapping, frozen JSON.

Specs and plans are shared between planners, workers and checkers; none of them may
change what another reads. `types.MappingProxyType` would do for maps but cannot be
pickled (worker processes need that), hence the small `FrozenMap`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, TypeVar

import numpy as np

from .errors import InvalidArgumentError

K = TypeVar("K")
V = TypeVar("V")


class FrozenMap(Mapping[K, V]):
    """A read-only, picklable mapping (keeps the order it was given)."""

    __slots__ = ("_data",)

    def __init__(self, items: Mapping[K, V] | Iterable[tuple[K, V]] = ()) -> None:
        self._data: dict[K, V] = dict(items)

    def __getitem__(self, key: K) -> V:
        return self._data[key]

    def __iter__(self) -> Iterator[K]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"


def readonly(array: Any) -> np.ndarray:
    """A read-only float64 copy, so a spec's arrays cannot be changed behind its back."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


def freeze_json(value: Any, name: str) -> Any:
    """The immutable form of JSON-like data (maps → sorted `FrozenMap`, sequences → tuples).

    Numpy scalars and arrays become plain Python numbers and tuples; non-finite numbers
    and anything JSON cannot hold raise `InvalidArgumentError` naming `name`, because a
    plan file must stay valid JSON.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise InvalidArgumentError(name, "must be a finite number", value=value)
        return float(value)
    if isinstance(value, Mapping):
        keys = list(value)
        if not all(isinstance(k, str) for k in keys):
            raise InvalidArgumentError(name, "keys must be strings", value=keys)
        return FrozenMap((k, freeze_json(value[k], f"{name}.{k}")) for k in sorted(keys))
    if isinstance(value, np.ndarray):
        return freeze_json(value.tolist(), name)
    if isinstance(value, (list, tuple)):
        return tuple(freeze_json(v, f"{name}[{i}]") for i, v in enumerate(value))
    raise InvalidArgumentError(name, "must be JSON data (number, string, bool, null, list or map)",
                               value=value)


def thaw_json(value: Any) -> Any:
    """The plain `dict`/`list` form of frozen JSON, for `json.dumps`."""
    if isinstance(value, Mapping):
        return {k: thaw_json(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [thaw_json(v) for v in value]
    return value

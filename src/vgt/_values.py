"""Value equality and hashing for frozen dataclasses that hold numpy arrays.

The equality numpy gives arrays is elementwise, so the ``__eq__`` a dataclass
writes for itself raises on array fields, and its ``__hash__`` fails on them.
:class:`ValueObject` compares field by field (arrays by shape and values) and
hashes the same values, so equal objects hash equal.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

__all__ = ["ValueObject", "hashable"]


def hashable(value: Any) -> Any:
    """A hashable stand-in for ``value``: arrays as (shape, values), sequences as tuples."""
    if isinstance(value, np.ndarray):
        return ("ndarray", value.shape, tuple(value.ravel().tolist()))
    if isinstance(value, list | tuple):
        return tuple(hashable(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


class ValueObject:
    """Mixin for ``@dataclass(frozen=True, eq=False)`` classes: equal when every field is."""

    def _key(self) -> tuple:
        return tuple(hashable(getattr(self, f.name)) for f in fields(self) if f.compare)  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        """Same class and every field equal (arrays: same shape and values)."""
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        """Hash of the class and the field values (consistent with ``==``)."""
        return hash((type(self).__name__, self._key()))

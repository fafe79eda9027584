"""Validation of arrays at the public boundary, done once."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError


def check_array(value: ArrayLike, name: str, last: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a finite float64 array whose trailing shape is ``last``.

    Raises
    ------
    InputError
        If it cannot be converted, has the wrong trailing shape, or holds
        NaN or infinity.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(name, value, "expected an array of numbers") from err
    if last is not None:
        k = len(last)
        if arr.ndim < k or arr.shape[arr.ndim - k :] != tuple(last):
            want = "(..., " + ", ".join(str(d) for d in last) + ")"
            raise InputError(name, f"array of shape {arr.shape}", f"expected shape {want}")
    # sum is finite iff every value is (nan and inf propagate; overflow of a
    # finite sum is caught by the exact test below); cheaper than isfinite + all
    if arr.size and not math.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise InputError(name, float(bad), "every value must be finite")
    return arr


def check_number(value, name: str, error: type[InputError] = InputError) -> float:
    """Return ``value`` as a finite float.

    Raises
    ------
    InputError
        (or the subclass ``error``) if it is not a number, or is NaN or infinite.
    """
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise error(name, value, "expected a number") from err
    if not np.isfinite(v):
        raise error(name, value, "must be finite")
    return v


def check_real(
    value: Any,
    name: str,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    strict: bool = False,
    finite: bool = False,
    error: type[InputError] = InputError,
) -> float:
    """Return an option's ``value`` as a float ``>= low`` (``> low`` if ``strict``) and ``< high``.

    A real number only (not a bool, not a string); NaN is refused, and so is
    infinity when ``finite``.

    Raises
    ------
    InputError
        (or the subclass ``error``) naming ``name`` and the value.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(name, value, "expected a real number")
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise error(name, value, "expected a finite real number" if finite else "not a number")
    if v < low or (strict and v == low) or not v < high:
        below = f" and < {high:g}" if high < math.inf else ""
        raise error(name, value, f"expected a number {'>' if strict else '>='} {low:g}{below}")
    return v


def check_integer(value: Any, name: str, low: int) -> int:
    """Return an option's ``value``, an integer ``>= low`` (not a bool), or raise InputError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise InputError(name, value, f"expected an integer >= {low}")
    return int(value)


def check_flag(value: Any, name: str) -> bool:
    """Return an option's ``value``, True or False, or raise InputError."""
    if not isinstance(value, bool):
        raise InputError(name, value, "expected True or False")
    return value

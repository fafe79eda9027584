"""Checking what a caller passes to a planner: the target, and options for a solver."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

from .._checks import check_array
from ..errors import InputError

__all__ = ["check_keyword_options", "check_target"]

_FLOAT64 = np.dtype(np.float64)


def check_target(target) -> np.ndarray:
    """Return ``target`` as a finite float array of shape (3,)."""
    if type(target) is np.ndarray and target.dtype is _FLOAT64 and target.shape == (3,):
        a, b, c = target.tolist()  # the common case, without check_array's numpy calls
        if abs(a) <= 1e150 and abs(b) <= 1e150 and abs(c) <= 1e150:  # False for NaN
            return target
    arr = check_array(target, "target")
    if arr.shape != (3,):
        raise InputError("target", f"array of shape {arr.shape}", "expected 3 numbers")
    if np.abs(arr).max() > 1e150:  # its squared distance would overflow double precision
        raise InputError("target", arr.tolist(), "is too far away to compute with (|x| > 1e150)")
    return arr


def check_keyword_options(solver: Callable[..., Any], options: dict[str, Any], where: str) -> None:
    """Raise :class:`~vgt.errors.InputError` naming the first option ``solver`` does not take.

    Parameters
    ----------
    solver : callable
        Its keyword parameters are the known options.
    options : dict
        The options a caller gave.
    where : str
        What the options are for, for the message (e.g. ``'method "paper"'``).
    """
    if not options:
        return
    known = _keyword_names(solver)
    unknown = sorted(set(options).difference(known))
    if unknown:
        name = unknown[0]
        raise InputError(
            name, options[name], f"unknown option for {where} (known: {', '.join(known)})"
        )


@functools.cache
def _keyword_names(solver: Callable[..., Any]) -> tuple[str, ...]:
    """The keyword parameters of ``solver`` after its first (the problem), in order."""
    params = inspect.signature(solver).parameters.values()
    known = [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return tuple(known[1:])

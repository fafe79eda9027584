"""Checking the keyword options a caller passes through to a solver."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

from ..errors import InputError

__all__ = ["check_keyword_options"]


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

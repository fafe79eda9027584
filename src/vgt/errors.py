"""The exception tree of `vgt`.

Every error the library raises on purpose is a :class:`VGTError`. Errors about
bad input are also :class:`ValueError`, so generic callers can catch them the
usual way. Each exception keeps its facts as attributes and builds its message
from them.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "AssemblyError",
    "GeometryError",
    "InputError",
    "PlanningError",
    "RunMismatchError",
    "SceneError",
    "UnreachableError",
    "VGTError",
]


class VGTError(Exception):
    """Base class of every error raised by `vgt`."""


class InputError(VGTError, ValueError):
    """An argument has the wrong shape or a non-finite or out-of-range value.

    Parameters
    ----------
    name : str
        The argument's name.
    value : object
        What was given (or a short description of it).
    reason : str
        What is wrong with it.
    """

    def __init__(self, name: str, value: Any, reason: str):
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"{name}: {reason} (got {value!r})")


class GeometryError(InputError):
    """A module or chain parameter is invalid (e.g. ``longeron <= batten / 2``)."""


class SceneError(InputError):
    """A scene file or scene dictionary has an unknown, missing or bad key.

    ``name`` is the dotted key, e.g. ``"obstacles[1].radius"``.
    """


class RunMismatchError(InputError):
    """An output folder holds an earlier run that this one may not be mixed with.

    Parameters
    ----------
    folder : str
        The output folder.
    differences : list of str
        What differs from the folder's run (e.g. ``"scene"``, ``"method"``), or
        ``["no resume"]`` when the folder holds a run and resuming was not asked.
    """

    def __init__(self, folder: str, differences: list[str]):
        self.folder = str(folder)
        self.differences = list(differences)
        if self.differences == ["no resume"]:
            reason = "holds an earlier run; resume it (resume=True, --resume) or use another folder"
        else:
            reason = (
                f"holds a run with another {', '.join(self.differences)}; it is not mixed "
                "with this one: use another folder"
            )
        super().__init__("out", self.folder, reason)


class UnreachableError(VGTError, ValueError):
    """A module cannot put its top centre at the requested point.

    Parameters
    ----------
    module : int
        Index of the module in the chain (0-based; the message counts from 1).
    point : array_like, shape (3,)
        The requested top centre in the module's local frame.
    reason : str
        Why: the point is behind the base, or the side with no real root.
    """

    def __init__(self, module: int, point: Any, reason: str):
        self.module = int(module)
        self.point = point
        self.reason = reason
        super().__init__(
            f"module {self.module + 1}: top centre {_fmt(point)} is not reachable: {reason}"
        )


class AssemblyError(VGTError, ValueError):
    """Actuator lengths for which the module cannot be assembled.

    Parameters
    ----------
    module : int
        Index of the module in the chain (0-based; the message counts from 1).
    lengths : array_like, shape (3,)
        The actuator lengths ``(l1, l2, l3)``.
    reason : str
        Why the closure equations have no solution on the assembly branch.
    """

    def __init__(self, module: int, lengths: Any, reason: str):
        self.module = int(module)
        self.lengths = lengths
        self.reason = reason
        super().__init__(
            f"module {self.module + 1}: actuator lengths {_fmt(lengths)} "
            f"cannot be assembled: {reason}"
        )


class PlanningError(VGTError):
    """A planner could not run on a problem (not: a problem solved without success).

    A well-posed problem that is not solved is a result whose ``status`` says
    what failed; this exception is for a solver that could not even produce a
    result. It carries both, so the caller can inspect them.
    """

    def __init__(self, message: str, problem: Any = None, result: Any = None):
        self.problem = problem
        self.result = result
        super().__init__(message)


def _fmt(x: Any) -> str:
    try:
        return "(" + ", ".join(f"{float(v):.6g}" for v in x) + ")"
    except (TypeError, ValueError):
        return repr(x)

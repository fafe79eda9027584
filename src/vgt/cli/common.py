"""The parts every ``vgt`` command shares, defined once.

Exit codes, the usage error and its parser, the finite-float argument type,
scene loading (``--config``), and output (JSON or text).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from typing import Any

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_GOAL_NOT_MET",
    "EXIT_OK",
    "Parser",
    "UsageError",
    "add_numbers_command",
    "add_scene_options",
    "emit",
    "exit_code",
    "finite_float",
    "fmt_rows",
    "fmt_vec",
    "load_scene_arg",
    "print_json",
    "triples",
]

#: Success.
EXIT_OK = 0
#: The problem was solved but the goal was not met (the output says which way).
EXIT_GOAL_NOT_MET = 1
#: Bad input: one line on stderr naming it, no traceback.
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad command-line input: reported on one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors raise :class:`UsageError` (no usage dump, no exit)."""

    def error(self, message: str):
        """Raise :class:`UsageError` with argparse's one-line ``message``."""
        raise UsageError(message)


def finite_float(text: str) -> float:
    """Argument type: a finite number (``nan`` and ``inf`` are rejected).

    Raises
    ------
    argparse.ArgumentTypeError
        With a one-line message naming the value.
    """
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"invalid float value: {text!r}") from err
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"every value must be finite, got {text}")
    return value


def triples(values: Sequence[float], name: str) -> list[list[float]]:
    """Group a flat list of numbers into rows of three (``name`` is the option, for errors)."""
    if len(values) == 0 or len(values) % 3:
        raise UsageError(f"{name}: expected a multiple of 3 numbers, got {len(values)}")
    return [list(values[i : i + 3]) for i in range(0, len(values), 3)]


def add_scene_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE`` and ``--json`` to a command's parser."""
    parser.add_argument(
        "--config", metavar="FILE", help="scene file (TOML); default: the paper's example"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_numbers_command(sub, name: str, help: str, option: str, metavar: str, run) -> None:
    """Register command ``name`` taking ``option`` N1 N2 ... (finite numbers) and the scene."""
    p = sub.add_parser(name, help=help)
    p.add_argument(option, type=finite_float, nargs="+", required=True, metavar=metavar)
    add_scene_options(p)
    p.set_defaults(func=run)


def load_scene_arg(args: argparse.Namespace):
    """The scene of ``--config``, or the paper's example without it."""
    from ..scene import load_scene, paper_example

    return load_scene(args.config) if args.config else paper_example()


def print_json(obj: Any) -> None:
    """Print ``obj`` as one JSON object on stdout (numpy scalars as floats)."""
    print(json.dumps(obj, default=float))


def emit(obj: Any, as_json: bool, text: str) -> None:
    """Print ``obj`` as JSON when ``as_json``, else ``text``."""
    if as_json:
        print_json(obj)
    else:
        print(text)


def exit_code(success: bool) -> int:
    """``EXIT_OK`` for a met goal, ``EXIT_GOAL_NOT_MET`` otherwise."""
    return EXIT_OK if success else EXIT_GOAL_NOT_MET


def fmt_rows(rows, width: int = 12) -> str:
    """Rows of numbers as aligned text, six decimals."""
    return "\n".join("  ".join(f"{v:{width}.6f}" for v in row) for row in rows)


def fmt_vec(v) -> str:
    """A vector as ``(x, y, z)`` with four decimals."""
    return "(" + ", ".join(f"{x:.4f}" for x in v) + ")"

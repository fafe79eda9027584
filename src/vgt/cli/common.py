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
    "add_map_options",
    "add_numbers_command",
    "add_scene_options",
    "emit",
    "exit_code",
    "finite_float",
    "fmt_rows",
    "fmt_vec",
    "load_scene_arg",
    "map_arguments",
    "positive_float",
    "print_json",
    "read_rows",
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


def positive_float(text: str) -> float:
    """Argument type: a finite number > 0 (a rate, a tolerance, a speed)."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def read_rows(path: str, option: str) -> list[list[str]]:
    """The non-blank rows of a CSV file; UsageError naming ``option`` if it cannot be read."""
    import csv

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except OSError as err:
        raise UsageError(f"{option}: cannot read {path} ({err.strerror})") from err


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


# ----------------------------------------------------------------- workspace maps


def add_map_options(p: argparse.ArgumentParser) -> None:
    """The options a map and a sweep share: box, targets, method, cluster, resume."""
    p.add_argument(
        "--box",
        type=finite_float,
        nargs=6,
        required=True,
        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
    )
    p.add_argument(
        "--step",
        type=finite_float,
        nargs="+",
        metavar="H",
        help="grid step (one number, or one per axis); targets are cell centres",
    )
    p.add_argument("--samples", type=int, metavar="N", help="N uniform samples instead of a grid")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the samples")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--method", default="default", choices=("default", "paper"))
    p.add_argument(
        "--workers", type=int, metavar="N", help="local cluster processes (default: one per core)"
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this existing Dask scheduler")
    p.add_argument(
        "--timeout",
        type=finite_float,
        default=10.0,
        metavar="S",
        help="seconds to wait for --scheduler (default 10)",
    )
    p.add_argument("--resume", action="store_true", help="continue the folder's interrupted run")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="warm starts: a target a single plan refuses without a proof is planned once more "
        "from the nearest forward-map witness or reached neighbour (rows may then reach more "
        "than vgt plan alone)",
    )
    p.add_argument(
        "--forward-samples",
        type=int,
        metavar="N",
        help="configurations of the forward map with --reuse (default 20000; 0: neighbours only)",
    )
    p.add_argument("--yes", action="store_true", help="allow more than a million targets")
    p.add_argument(
        "--batch-size", type=int, metavar="N", help="targets per task (default: measured)"
    )
    p.add_argument(
        "--tip-tol",
        type=finite_float,
        metavar="T",
        help="largest tip error of a reached target (default 1e-6 * batten)",
    )
    p.add_argument("--no-pictures", action="store_true", help="skip the PNG pictures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def map_arguments(args: argparse.Namespace) -> dict:
    """Keyword arguments of :func:`vgt.maps.workspace` from the shared options."""
    if (args.step is None) == (args.samples is None):
        raise UsageError("give exactly one of --step H or --samples N")
    if args.step is not None and len(args.step) not in (1, 3):
        raise UsageError(f"--step: expected 1 or 3 numbers, got {len(args.step)}")
    if args.timeout <= 0:
        raise UsageError(f"--timeout: must be > 0, got {args.timeout}")
    if args.forward_samples is not None and not args.reuse:
        raise UsageError("--forward-samples: only with --reuse")
    extra = {} if args.forward_samples is None else {"forward_samples": args.forward_samples}
    return {
        **extra,
        "box": args.box,
        "step": None if args.step is None else (args.step[0] if len(args.step) == 1 else args.step),
        "samples": args.samples,
        "seed": args.seed,
        "method": args.method,
        "out": args.out,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "connect_timeout": args.timeout,
        "resume": args.resume,
        "reuse": args.reuse,
        "confirm": args.yes,
        "batch_size": args.batch_size,
        "tip_tol": args.tip_tol,
        "pictures": not args.no_pictures,
        "progress": not args.quiet,
    }

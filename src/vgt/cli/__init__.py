"""Command line: ``vgt reproduce | plan | move | track | servo | workspace | ...``.

``main(argv=None) -> int``. Each command lives in its own module (``fk``, ``ik``, ``plan``,
``reproduce``, ``move``, ``track``, ``servo``, ``workspace``, ``sweep``, ``statics``) with
``add_parser(sub)`` and ``run(args)``; the shared parts are in :mod:`vgt.cli.common`. Heavy
imports happen inside the commands. Exit codes: 0 success; 1 solved but the goal was not met;
2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import VGTError
from . import fk, ik, move, plan, reproduce, servo, statics, sweep, track, workspace
from .common import EXIT_BAD_INPUT, EXIT_GOAL_NOT_MET, EXIT_OK, Parser, UsageError

__all__ = ["EXIT_BAD_INPUT", "EXIT_GOAL_NOT_MET", "EXIT_OK", "build_parser", "main"]

_COMMANDS = (reproduce, plan, move, track, servo, workspace, sweep, statics, fk, ik)
_EXTRAS = {
    "matplotlib": "plot",
    "ruckig": "motion",
    "ompl": "motion",
    "tqdm": "progress",
    "dask": "workspace",
    "distributed": "workspace",
    "pyarrow": "workspace",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vgt``."""
    from .._version import __version__

    parser = Parser(prog="vgt", description="Kinematics and planning of VGT manipulators.")
    parser.add_argument("--version", action="version", version=f"vgt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in _COMMANDS:
        command.add_parser(sub)
    return parser


def _report_error(message: str) -> int:
    print(f"vgt: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vgt`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except SystemExit as done:  # --help, --version: argparse printed and "exited"
        return done.code if isinstance(done.code, int) else EXIT_OK
    except (UsageError, VGTError) as err:
        return _report_error(str(err).splitlines()[0] if str(err) else type(err).__name__)
    except ModuleNotFoundError as err:  # an optional extra that is not installed
        extra = _EXTRAS.get((err.name or "").split(".")[0])
        hint = f" (pip install 'vgt[{extra}]')" if extra else ""
        return _report_error(f"this command needs the package {err.name!r}{hint}")
    except BrokenPipeError:  # e.g. `vgt ... | head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as err:  # an output path that cannot be written, a file that cannot be read
        where = f" {err.filename}" if err.filename else ""
        return _report_error(f"cannot use{where}: {err.strerror or err}")
    except KeyboardInterrupt:
        print("vgt: interrupted", file=sys.stderr)
        return 130

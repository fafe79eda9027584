"""Command line: ``vgt reproduce | plan | move | fk | ik``.

``main(argv=None) -> int``. Heavy imports happen inside the commands. Exit
codes: 0 success; 1 solved but the goal was not met; 2 bad input (one line on
stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from .errors import VGTError

EXIT_OK, EXIT_GOAL_NOT_MET, EXIT_BAD_INPUT = 0, 1, 2
_EXTRAS = {"matplotlib": "plot", "ruckig": "motion", "tqdm": "progress"}


class _UsageError(Exception):
    """Bad command-line input detected by argparse."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2, no usage dump
        raise _UsageError(message)


def _triples(values: Sequence[float], name: str) -> list[list[float]]:
    if len(values) == 0 or len(values) % 3:
        raise _UsageError(f"{name}: expected a multiple of 3 numbers, got {len(values)}")
    for v in values:
        if not math.isfinite(v):
            raise _UsageError(f"{name}: every value must be finite, got {v}")
    return [list(values[i : i + 3]) for i in range(0, len(values), 3)]


def _scene(args):
    from .scene import load_scene, paper_example

    return load_scene(args.config) if args.config else paper_example()


def _emit(obj, as_json: bool, text: str) -> None:
    if as_json:
        print(json.dumps(obj))
    else:
        print(text)


def _fmt_rows(rows, width=12) -> str:
    return "\n".join("  ".join(f"{v:{width}.6f}" for v in row) for row in rows)


def cmd_fk(args) -> int:
    """Forward kinematics of the chain given actuator lengths."""
    from .chain import chain_fk

    lengths = _triples(args.lengths, "--lengths")
    pose = chain_fk(_scene(args).module, lengths)  # any number of modules of the scene's type
    out = {
        "nodes": pose.nodes.tolist(),
        "rotations": pose.rotations.tolist(),
        "tip": pose.tip.tolist(),
    }
    _emit(
        out,
        args.json,
        "nodes (x y z):\n" + _fmt_rows(pose.nodes) + "\ntip: " + _fmt_rows([pose.tip]),
    )
    return EXIT_OK


def cmd_ik(args) -> int:
    """Inverse kinematics of the chain given node positions."""
    from .chain import chain_ik

    nodes = _triples(args.nodes, "--nodes")
    act = chain_ik(_scene(args).module, nodes)
    _emit({"actuators": act.tolist()}, args.json, "actuators (l1 l2 l3):\n" + _fmt_rows(act))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vgt``."""
    parser = _Parser(prog="vgt", description="Kinematics and planning of VGT manipulators.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p):
        p.add_argument(
            "--config", metavar="FILE", help="scene file (TOML); default: the paper's example"
        )
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    p = sub.add_parser("fk", help="forward kinematics: actuator lengths -> nodes")
    p.add_argument("--lengths", type=float, nargs="+", required=True, metavar="L")
    common(p)
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("ik", help="inverse kinematics: nodes -> actuator lengths")
    p.add_argument("--nodes", type=float, nargs="+", required=True, metavar="X")
    common(p)
    p.set_defaults(func=cmd_ik)

    _add_planning_commands(sub, common)
    return parser


def _add_planning_commands(sub, common) -> None:
    from . import cli_planning

    cli_planning.add_commands(sub, common)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vgt`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except (_UsageError, VGTError) as err:
        print(f"vgt: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ModuleNotFoundError as err:  # an optional extra that is not installed
        extra = _EXTRAS.get((err.name or "").split(".")[0])
        hint = f" (pip install 'vgt[{extra}]')" if extra else ""
        print(f"vgt: error: this command needs the package {err.name!r}{hint}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `vgt ... | head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as err:  # an output path that cannot be written, a file that cannot be read
        where = f" {err.filename}" if err.filename else ""
        print(f"vgt: error: cannot use{where}: {err.strerror or err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("vgt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

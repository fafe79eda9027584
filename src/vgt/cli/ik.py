"""``vgt ik``: inverse kinematics, node positions -> actuator lengths."""

from __future__ import annotations

import argparse

from .common import (
    EXIT_OK,
    add_scene_options,
    emit,
    finite_float,
    fmt_rows,
    load_scene_arg,
    triples,
)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``ik`` on the sub-parsers ``sub``."""
    p = sub.add_parser("ik", help="inverse kinematics: nodes -> actuator lengths")
    p.add_argument("--nodes", type=finite_float, nargs="+", required=True, metavar="X")
    add_scene_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Inverse kinematics of a chain of the scene's module type from its node positions."""
    from ..chain import chain_ik

    nodes = triples(args.nodes, "--nodes")
    act = chain_ik(load_scene_arg(args).module, nodes)
    emit({"actuators": act.tolist()}, args.json, "actuators (l1 l2 l3):\n" + fmt_rows(act))
    return EXIT_OK

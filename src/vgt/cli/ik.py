"""``vgt ik``: inverse kinematics, node positions -> actuator lengths."""

from __future__ import annotations

import argparse

from .common import EXIT_OK, add_numbers_command, emit, fmt_rows, load_scene_arg, triples

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``ik`` on the sub-parsers ``sub``."""
    add_numbers_command(
        sub, "ik", "inverse kinematics: nodes -> actuator lengths", "--nodes", "X", run
    )


def run(args: argparse.Namespace) -> int:
    """Inverse kinematics of a chain of the scene's module type from its node positions."""
    from ..chain import chain_ik

    nodes = triples(args.nodes, "--nodes")
    act = chain_ik(load_scene_arg(args).module, nodes)
    emit({"actuators": act.tolist()}, args.json, "actuators (l1 l2 l3):\n" + fmt_rows(act))
    return EXIT_OK

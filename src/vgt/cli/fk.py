"""``vgt fk``: forward kinematics, actuator lengths -> node positions."""

from __future__ import annotations

import argparse

from .common import EXIT_OK, add_numbers_command, emit, fmt_rows, load_scene_arg, triples

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``fk`` on the sub-parsers ``sub``."""
    add_numbers_command(
        sub, "fk", "forward kinematics: actuator lengths -> nodes", "--lengths", "L", run
    )


def run(args: argparse.Namespace) -> int:
    """Forward kinematics of a chain of the scene's module type (any number of modules)."""
    from ..chain import chain_fk

    lengths = triples(args.lengths, "--lengths")
    pose = chain_fk(load_scene_arg(args).module, lengths)
    out = {
        "nodes": pose.nodes.tolist(),
        "rotations": pose.rotations.tolist(),
        "tip": pose.tip.tolist(),
    }
    text = "nodes (x y z):\n" + fmt_rows(pose.nodes) + "\ntip: " + fmt_rows([pose.tip])
    emit(out, args.json, text)
    return EXIT_OK

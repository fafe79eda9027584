"""``vgt statics``: actuator and member forces, tip compliance and deflection under a load."""

from __future__ import annotations

import argparse

from .common import (
    EXIT_OK,
    add_scene_options,
    emit,
    finite_float,
    fmt_rows,
    fmt_vec,
    load_scene_arg,
    triples,
)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """Register ``statics`` on the sub-parsers ``sub``."""
    p = sub.add_parser(
        "statics", help="loads: actuator and member forces, tip compliance, deflection"
    )
    p.add_argument("--lengths", type=finite_float, nargs="+", required=True, metavar="L")
    p.add_argument(
        "--force", type=finite_float, nargs=3, metavar=("FX", "FY", "FZ"),
        help="force on the end plate, world frame (default: the scene's [loads] tip_force)",
    )  # fmt: skip
    p.add_argument(
        "--moment", type=finite_float, nargs=3, metavar=("MX", "MY", "MZ"),
        help="moment on the end plate about the tip (default: [loads] tip_moment)",
    )  # fmt: skip
    add_scene_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Statics of a chain of the scene's module type (any number of modules), its [loads]."""
    from ..loads import statics
    from ..scene import Scene
    from ..truss import member_table

    lengths = triples(args.lengths, "--lengths")
    base = load_scene_arg(args)
    scene = Scene(base.module, len(lengths), loads=base.loads)
    st = statics(scene, lengths, force=args.force, moment=args.moment)
    labels = member_table(scene.n_modules, scene.module.joint_offset > 0).label
    out: dict = {
        "actuator_forces": st.actuator_forces.tolist(),
        "member_forces": st.member_forces.tolist(),
        "member_labels": list(labels),
        "force": st.wrench[:3].tolist(),
        "moment": st.wrench[3:].tolist(),
    }
    text = [
        f"load: force {fmt_vec(st.wrench[:3])}, moment about the tip {fmt_vec(st.wrench[3:])}",
        "actuator forces (l1 l2 l3 per module, tension positive):",
        fmt_rows(st.actuator_forces),
        "member forces (tension positive):",
        *(
            f"  {label:<32} {force:14.6f}"
            for label, force in zip(labels, st.member_forces, strict=True)
        ),
    ]
    if st.compliance is not None and st.deflection is not None:
        out["compliance"] = st.compliance.tolist()
        out["deflection"] = st.deflection.tolist()
        text += [
            "tip compliance (rows and columns v, then omega):",
            fmt_rows(st.compliance, width=14),
            "deflection (dx dy dz, then rotation rx ry rz in rad): "
            + fmt_rows([st.deflection], width=14).strip(),
        ]
    else:
        text.append("no compliance: the scene's [loads] has no actuator_stiffness")
    emit(out, args.json, "\n".join(text))
    return EXIT_OK

"""``vgt reproduce``: the paper's example (Tables 1-2, Figures 6-8) run and compared.

:func:`reproduce_paper` runs the paper's Algorithm 1 from its start on its ten
targets and returns the rows; :func:`format_report` prints Table 2 side by
side with ours and the closed-form optimum of docs/conventions.md (problem (17)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .planning import PlanResult, solve_paper_sqp
from .planning.api import attach_actuators, paper_problem
from .planning.paper import data as pd
from .scene import Scene, paper_example

__all__ = ["PaperReproduction", "format_report", "reproduce_paper"]


@dataclass(frozen=True)
class PaperReproduction:
    """Our answers to the paper's ten targets.

    Attributes
    ----------
    targets, paper, ours, closed_form : arrays, shape (10, 3)
        Targets, the paper's printed ``O_3``, our ``O_3``, the closed-form optimum's ``O_3``.
    results : list of PlanResult
    er, ea : float
        Our ``Er`` (fraction) and ``Ea`` (mm).
    mean_time : float
        Mean solve time per target (s), this machine.
    scene : Scene
    """

    targets: np.ndarray
    paper: np.ndarray
    ours: np.ndarray
    closed_form: np.ndarray
    results: list[PlanResult]
    er: float
    ea: float
    mean_time: float
    scene: Scene


def reproduce_paper(repeats: int = 3) -> PaperReproduction:
    """Run Algorithm 1 on the paper's ten targets from its ``X_0`` and ``lambda_0``.

    ``repeats`` solves of each target are timed and the fastest kept, so the
    mean time is not dominated by first-call overheads.
    """
    scene = paper_example()
    results, times, closed = [], [], []
    for target in pd.PAPER_TARGETS:
        problem = paper_problem(scene, target, x0=pd.PAPER_X0, lambda0=pd.PAPER_LAMBDA0)
        runs = [
            solve_paper_sqp(problem, second_order_correction=True) for _ in range(max(1, repeats))
        ]
        best = min(runs, key=lambda r: r.solve_time)
        results.append(attach_actuators(best, scene))
        times.append(best.solve_time)
        closed.append(problem.closed_form_optimum().reshape(-1, 3)[-1])
    ours = np.array([r.tip for r in results])
    er, ea = pd.relative_and_absolute_error(ours, pd.PAPER_TARGETS)
    return PaperReproduction(
        pd.PAPER_TARGETS,
        pd.PAPER_OUTPUTS,
        ours,
        np.array(closed),
        results,
        er,
        ea,
        float(np.mean(times)),
        scene,
    )


def format_report(rep: PaperReproduction) -> str:
    """Table 2 side by side (paper, ours, difference, closed form), then Er, Ea and time."""
    lines = [
        "Table 2 of Yang, Jiang & Hu (2015) reproduced: Algorithm 1 from the paper's X_0 (mm)",
        "",
        f"{'#':>2}  {'target S_t':>24}  {'paper O_3':>26}  {'ours O_3':>26}  "
        f"{'|ours-paper|':>12}  {'|ours-closed form|':>18}  {'it':>3}  "
        "verdict on the real actuators",
    ]

    def vec(v, w=8, p=2):
        return " ".join(f"{x:{w}.{p}f}" for x in v)

    for j, res in enumerate(rep.results):
        diff = np.abs(rep.ours[j] - rep.paper[j]).max()
        cf = np.abs(rep.ours[j] - rep.closed_form[j]).max()
        lines.append(
            f"{j + 1:>2}  {vec(rep.targets[j], 7, 0)}  {vec(rep.paper[j])}  {vec(rep.ours[j])}  "
            f"{diff:12.4f}  {cf:18.2e}  {res.iterations:>3}  {_verdict(res)}"
        )
    er_cf, ea_cf = pd.relative_and_absolute_error(rep.closed_form, rep.targets)
    lines += [
        "",
        f"relative error Er : ours {100 * rep.er:.4f} %   closed form {100 * er_cf:.4f} %   "
        f"paper {100 * pd.PAPER_ER:.2f} %",
        f"absolute error Ea : ours {rep.ea:.4f} mm   closed form {ea_cf:.4f} mm   "
        f"paper {pd.PAPER_EA} mm",
        f"mean solve time   : ours {1e3 * rep.mean_time:.3f} ms (this machine, Python)   "
        f"paper {1e3 * pd.PAPER_MEAN_TIME_S:.0f} ms (Matlab 2013b, Core2 Duo 2.93 GHz)",
        f"largest |ours - paper| = {np.abs(rep.ours - rep.paper).max():.4f} mm "
        "(the paper prints two decimals)",
        f"Algorithm 1 converged on {sum(_solver_converged(r) for r in rep.results)} of "
        f"{len(rep.results)} targets; {sum(r.success for r in rep.results)} plans keep every "
        "actuator in its stroke (the paper's rod limits do not bound the bend).",
    ]
    return "\n".join(lines)


def _solver_converged(res: PlanResult) -> bool:
    return res.status in ("converged", "stroke_violation", "unreachable")


def _verdict(res: PlanResult) -> str:
    margin = res.diagnostics.get("stroke_margin")
    if res.status == "converged":
        return f"ok, stroke margin {margin:.2f}"
    return f"{res.status}: {res.message}"

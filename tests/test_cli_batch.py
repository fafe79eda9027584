import json

import numpy as np

from vgt.cli import main
from vgt.planning.paper import data as pd


def test_plan_targets_file_matches_single_plans(tmp_path, capsys):
    path = tmp_path / "t.csv"
    np.savetxt(path, pd.PAPER_TARGETS[1:4], delimiter=",", header="x,y,z", comments="")
    assert main(["plan", "--targets", str(path), "--method", "paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["tip"], pd.PAPER_OUTPUTS[1:4], atol=0.01)


def test_bad_targets_file(tmp_path, capsys):
    path = tmp_path / "t.csv"
    path.write_text("x,y,z\n1,2,3\n1,2\n")
    assert main(["plan", "--targets", str(path), "--method", "paper"]) == 2
    assert "line 3" in capsys.readouterr().err


def test_batch_applies_the_stroke_verdict(tmp_path, capsys):
    path = tmp_path / "t.csv"
    np.savetxt(path, pd.PAPER_TARGETS[[0, 1, 7]], delimiter=",")
    assert main(["plan", "--targets", str(path), "--method", "paper", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == ["stroke_violation", "converged", "stroke_violation"]


def test_default_method_batch_over_processes_equals_single_plans(tmp_path, capsys):
    import vgt

    scene = vgt.paper_example()
    targets = [[2433.0, -85.0, 100.0], [2350.0, -126.0, -126.0], [2560.0, 0.0, 0.0]]
    path = tmp_path / "t.csv"
    np.savetxt(path, targets, delimiter=",")
    code = main(["plan", "--targets", str(path), "--workers", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    single = [vgt.plan(scene, t) for t in targets]
    assert out["status"] == [r.status for r in single]
    np.testing.assert_allclose(out["tip"], [r.tip for r in single], atol=1e-9)
    assert code == (0 if all(r.success for r in single) else 1)

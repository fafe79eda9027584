import csv
import json
from pathlib import Path

import numpy as np

from vgt.cli import main

EXAMPLE = str(Path(__file__).parent.parent / "examples" / "obstacles.toml")
TARGET = ["3096", "-628", "-624"]


def test_move_writes_table_viewer_and_plots(tmp_path, capsys):
    out, html, plots = tmp_path / "m.csv", tmp_path / "m.html", tmp_path / "plots"
    argv = ["move", "--target", *TARGET, "--config", EXAMPLE, "--rate", "20", "--json"]
    argv += ["--out", str(out), "--html", str(html), "--plots", str(plots)]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["success"] and summary["certified"]
    assert summary["min_clearance_along_motion"] >= 20.0
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:4] == ["t", "l1_1", "l1_2", "l1_3"]
    assert header[-2:] == ["clearance", "self_clearance"]
    assert header[13:16] == ["x1", "y1", "z1"] and len(header) == 1 + 12 + 12 + 2
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(table[-1, 22:25], [float(v) for v in TARGET], atol=1e-6)
    assert np.all(np.diff(table[:, 0]) > 0)
    text = html.read_text()
    assert "<canvas" in text and "http://" not in text.replace("http://www.w3.org", "")
    assert (plots / "goal.png").stat().st_size > 10_000
    assert (plots / "motion.png").stat().st_size > 10_000


def test_move_from_a_colliding_start_is_not_a_success(capsys):
    # the paper's scene: the straight mid-stroke arm already crosses its sphere
    assert main(["move", "--target", "2433", "-85", "100", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is False and "start" in out["message"]

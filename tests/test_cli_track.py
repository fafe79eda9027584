"""``vgt track``: exit codes, the path file, the table and the summary."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.cli import main

from tests.support.motion_scenes import bump

FREE = "examples/obstacles.toml"


def write_path(tmp_path, rows, header="x,y,z"):
    f = tmp_path / "path.csv"
    f.write_text(
        header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n"
    )
    return str(f)


def witness(k=11):
    scene = replace(vgt.paper_example(), obstacles=())
    return vgt.fk(scene, bump(scene, np.linspace(0.0, 0.5, k))).tip


def free_config(tmp_path):
    cfg = tmp_path / "free.toml"
    cfg.write_text(
        "[module]\nbatten = 475.0\nlongeron = 475.0\njoint_offset = 82.0\n"
        "actuator_min = 493.0157\nactuator_max = 665.2070\n[chain]\nmodules = 3\n"
    )
    return str(cfg)


def test_track_writes_the_table_and_succeeds(tmp_path, capsys):
    tip = witness()
    out = tmp_path / "t.csv"
    argv = ["track", "--path", write_path(tmp_path, tip), "--config", free_config(tmp_path)]
    assert main([*argv, "--rate", "10", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["success"] and summary["status"] == "success"
    assert summary["max_tip_error"] <= 0.1
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "t" and rows[0][-3:] == ["clearance", "self_clearance", "tip_error"]
    table = np.array(rows[1:], dtype=float)
    assert table[:, -1].max() <= 0.1 and len(table) == summary["samples"]


def test_unreachable_path_exits_1_with_where_and_why(tmp_path, capsys):
    tip = witness()
    far = tip[-1] + 3000.0 * (tip[-1] - tip[-2]) / np.linalg.norm(tip[-1] - tip[-2])
    argv = ["track", "--path", write_path(tmp_path, np.vstack([tip, far])), "--rate", "5"]
    assert main([*argv, "--config", free_config(tmp_path), "--json"]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["success"] is False and summary["status"] == "unreachable"
    assert summary["failure"]["arc_length"] > 0 and summary["failure"]["why"]


def test_bad_path_files_exit_2_on_one_line(tmp_path, capsys):
    cases = [
        write_path(tmp_path, [[0, 0, 0], [1, 0, 0]], header="a,b,c"),
        write_path(tmp_path, [[0, 0], [1, 0]], header="x,y,z"),
        write_path(tmp_path, [[0, 0, 0]]),
        str(tmp_path / "missing.csv"),
    ]
    for f in cases:
        assert main(["track", "--path", f]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
    assert main(["track", "--path", cases[0], "--tolerance", "0"]) == 2
    assert main(["track", "--path", cases[0], "--speed", "nan"]) == 2


def test_move_timings_smooth_and_stops(capsys):
    argv = ["move", "--target", "3096", "-628", "-624", "--config", FREE, "--rate", "10", "--json"]
    out = {}
    for timing in ("smooth", "stops"):
        assert main([*argv, "--timing", timing]) == 0
        out[timing] = json.loads(capsys.readouterr().out)
    for summary in out.values():
        assert summary["success"] and summary["certified"]
        assert summary["duration_s"] >= summary["time_optimal_bound_s"] * (1 - 1e-9)
    # a straight move here: Ruckig is exactly optimal, the smooth timing (TOPP-RA on its
    # grid, then bounded jerk) within 0.3 % (0.24 % for the structured planner's goal)
    assert out["stops"]["duration_s"] == pytest.approx(out["stops"]["time_optimal_bound_s"])
    assert out["smooth"]["duration_s"] <= 1.003 * out["smooth"]["time_optimal_bound_s"]
    assert main([*argv, "--timing", "fast"]) == 2

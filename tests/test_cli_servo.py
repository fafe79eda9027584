"""``vgt servo``: targets on stdin, one CSV command per line on stdout, judged independently."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vgt
from vgt.cli import main
from vgt.motion import csv_columns

from tests.support.truss_oracle import solve_truss_chain
from tests.test_servo import _own_clearance

EXAMPLE = str(Path(__file__).parent.parent / "examples" / "obstacles.toml")


def _targets(scene, count=300, hold=400) -> np.ndarray:
    tip0 = vgt.fk(scene, scene.start_actuators).tip
    s = np.linspace(0.0, 1.0, count)[:, None]
    line = tip0 + s * np.array([-100.0, 250.0, 150.0])
    return np.vstack([line, np.repeat(line[-1:], hold, axis=0)])


def _run(monkeypatch, capsys, text: str, argv) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    code = main(["servo", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_servo_streams_one_judged_command_per_line(monkeypatch, capsys):
    scene = vgt.load_scene(EXAMPLE)
    targets = _targets(scene)
    lines = [" ".join(repr(float(v)) for v in p) for p in targets]
    lines.insert(5, "")  # blank lines and comments are skipped
    lines.insert(9, "# a comment")
    lines[20] = lines[20].replace(" ", ", ")  # commas are separators too
    rate = 100.0
    argv = ["--config", EXAMPLE, "--rate", str(rate)]
    code, out, err = _run(monkeypatch, capsys, "\n".join(lines) + "\n", argv)
    assert code == 0 and err == ""
    rows = list(csv.reader(io.StringIO(out)))
    n = scene.n_modules
    assert rows[0] == [*csv_columns(n), "tip_error", "status"]
    body = rows[1:]
    assert len(body) == len(targets)
    assert {len(r) for r in body} == {len(rows[0])}  # a value for every column of the header
    assert {r[-1] for r in body} <= {"tracking", "settled", "blocked", "limit"}
    assert body[-1][-1] == "settled"
    table = np.array([r[:-1] for r in body], dtype=float)
    np.testing.assert_allclose(table[:, 0], np.arange(1, len(body) + 1) / rate, rtol=1e-12)
    act = table[:, 1 : 1 + 3 * n].reshape(-1, n, 3)
    nodes = table[:, 1 + 3 * n : 1 + 6 * n].reshape(-1, n, 3)
    clear, self_clear, tip_error = table[:, -3], table[:, -2], table[:, -1]
    g, lim = scene.module, scene.motion
    assert act.min() >= g.actuator_min and act.max() <= g.actuator_max
    lengths = np.concatenate([scene.start_actuators[None]] * 2 + [act])
    vel = np.diff(lengths, axis=0)
    assert np.abs(vel).max() <= lim.max_velocity / rate + 1e-9
    assert np.abs(np.diff(vel, axis=0)).max() <= lim.max_acceleration / rate**2 + 1e-9
    np.testing.assert_allclose(tip_error, np.linalg.norm(nodes[:, -1] - targets, axis=1), atol=1e-9)
    assert tip_error[-1] <= 0.1
    assert (self_clear >= scene.planner.required_self_clearance - 1e-9).all()
    assert _own_clearance(scene, act).min() >= scene.planner.clearance - 1e-9
    # every member of every 10th command measured: sampled within 1 of the least distance above
    # it, polished exactly near the required clearance
    own = _own_clearance(scene, act[::10], margin=np.inf)
    assert np.all(clear[::10] <= own + 1e-6) and np.all(clear[::10] >= own - 1.0)
    for k in (0, len(body) // 2, len(body) - 1):
        sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act[k])
        np.testing.assert_allclose(nodes[k], sol.nodes, atol=1e-6)


def test_servo_takes_a_normal_per_line(monkeypatch, capsys):
    scene = vgt.load_scene(EXAMPLE)
    tip0 = vgt.fk(scene, scene.start_actuators).tip
    line = " ".join(f"{v:.6f}" for v in [*tip0, 1.0, 0.05, 0.0])
    code, out, _ = _run(monkeypatch, capsys, (line + "\n") * 50, ["--config", EXAMPLE])
    assert code == 0
    assert len(list(csv.reader(io.StringIO(out)))) == 51


@pytest.mark.parametrize(
    "bad", ["1 2", "1 2 3 4", "1 2 x", "1 2 nan", "2400 0 0 0 0 0", "1 2 3 4 5 6 7"]
)
def test_a_bad_line_exits_2_with_one_line_naming_it(monkeypatch, capsys, bad):
    scene = vgt.load_scene(EXAMPLE)
    good = " ".join(f"{v:.3f}" for v in vgt.fk(scene, scene.start_actuators).tip)
    code, out, err = _run(monkeypatch, capsys, f"{good}\n{bad}\n{good}\n", ["--config", EXAMPLE])
    assert code == 2
    assert err.count("\n") == 1 and "stdin line 2" in err
    assert len(out.splitlines()) == 2  # the header and the first command were written


def test_a_bad_rate_exits_2(monkeypatch, capsys):
    code, out, err = _run(monkeypatch, capsys, "", ["--config", EXAMPLE, "--rate", "0"])
    assert code == 2 and "--rate" in err and out == ""


def test_servo_round_trip_through_a_pipe():
    scene = vgt.load_scene(EXAMPLE)
    targets = _targets(scene, count=40, hold=10)
    text = "".join(" ".join(f"{v:.6f}" for v in p) + "\n" for p in targets)
    done = subprocess.run(
        [sys.executable, "-m", "vgt", "servo", "--config", EXAMPLE, "--rate", "200"],
        input=text, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = list(csv.reader(io.StringIO(done.stdout)))
    assert rows[0][:2] == ["t", "l1_1"] and len(rows) == 1 + len(targets)
    helped = subprocess.run(
        [sys.executable, "-m", "vgt", "servo", "--help"], capture_output=True, text=True,
        timeout=300, check=False,
    )  # fmt: skip
    assert helped.returncode == 0 and "--rate" in helped.stdout and "--config" in helped.stdout

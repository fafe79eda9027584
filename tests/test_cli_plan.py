import json

import pytest

from vgt.cli import main

from tests.support.numerics import PLAN_JSON_KEYS

GOOD = """
[module]
batten = 475.0
longeron = 475.0
joint_offset = 82.0
actuator_min = 493.0157
actuator_max = 665.2070
[chain]
modules = 3
"""


def test_plan_paper_json(capsys):
    assert main(["plan", "--target", "2433", "-85", "100", "--method", "paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in PLAN_JSON_KEYS:
        assert key in out
    assert out["success"] is True and len(out["actuators"]) == 3


def test_plan_stroke_violation_exits_1(capsys):
    assert main(["plan", "--target", "2300", "-150", "-150", "--method", "paper", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "stroke_violation" and out["success"] is False


def write(tmp_path, text):
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    ("extra_args", "config", "needle"),
    [
        (["--target", "nan", "0", "0"], None, "finite"),
        (["--target", "inf", "0", "0"], None, "finite"),
        (["--target", "1", "2"], None, "expected 3"),
        (["--target", "1", "2", "3", "--method", "nope"], None, "unknown method"),
        (["--target", "1e200", "0", "0"], None, "too far away"),
        (
            ["--target", "2400", "0", "0"],
            GOOD + '[[obstacles]]\ntype = "sphere"\ncenter = [0, 0, 0]\nradius = -5.0\n',
            "obstacles[0].radius",
        ),
        (
            ["--target", "2400", "0", "0"],
            GOOD + "[paper]\nrod_min = 900.0\nrod_max = 850.0\n",
            "paper.rod_min",
        ),
        (
            ["--target", "2400", "0", "0"],
            GOOD.replace("modules = 3", "modules = 0"),
            "chain.modules",
        ),
        (["--target", "2400", "0", "0"], GOOD.replace("batten = 475.0\n", ""), "module.batten"),
        (["--target", "2400", "0", "0"], GOOD + "[chain2]\n", "chain2"),
        (["--target", "2400", "0", "0"], "not toml [", "invalid TOML"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, capsys, extra_args, config, needle):
    argv = ["plan", "--method", "paper", *extra_args]
    if config is not None:
        argv += ["--config", write(tmp_path, config)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_missing_config_file(capsys):
    assert main(["plan", "--target", "1", "2", "3", "--config", "/nonexistent.toml"]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_reproduce_writes_figures(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "0.5464 %" in out and "8.1527 mm" in out and "233 ms" in out
    for name in ("figure6_x.png", "figure7_y.png", "figure8_z.png", "errors.png", "arm_3d.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_reproduce_into_an_unusable_folder_is_bad_input(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["reproduce", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert "cannot use" in err and err.count("\n") == 1

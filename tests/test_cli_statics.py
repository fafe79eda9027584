"""``vgt statics``: its JSON keys (docs/loads.md), the scene's [loads], bad input exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

import vgt
from vgt.cli import main

SCENE = """
[module]
batten = 475.0
longeron = 475.0
joint_offset = 82.0
actuator_min = 493.0157
actuator_max = 665.207

[chain]
modules = 2

[loads]
tip_force = [0.0, 0.0, -2000.0]
tip_moment = [1000.0, 0.0, 0.0]
actuator_force_max = 5000.0
actuator_stiffness = 2.0e4
"""

LENGTHS = ["500", "560", "620", "550", "540", "530"]


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "loads.toml"
    path.write_text(SCENE)
    return str(path)


def test_json_has_the_interface_keys_and_the_scene_load(capsys, config):
    assert main(["statics", "--lengths", *LENGTHS, "--config", config, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"actuator_forces", "member_forces", "compliance", "deflection"} <= set(out)
    scene = vgt.load_scene(config)
    act = np.array(LENGTHS, dtype=float).reshape(2, 3)
    jac = vgt.chain.chain_jacobian(scene.module, act)
    wrench = np.array([0.0, 0.0, -2000.0, 1000.0, 0.0, 0.0])
    np.testing.assert_allclose(out["actuator_forces"], (jac.T @ wrench).reshape(2, 3), rtol=1e-12)
    np.testing.assert_allclose(out["compliance"], jac @ jac.T / 2.0e4, rtol=1e-12)
    np.testing.assert_allclose(out["deflection"], jac @ jac.T @ wrench / 2.0e4, rtol=1e-12)
    assert len(out["member_forces"]) == 3 + 21 * 2 == len(out["member_labels"])


def test_force_and_moment_override_the_scene(capsys, config):
    argv = ["statics", "--lengths", *LENGTHS, "--config", config, "--json"]
    assert main([*argv, "--force", "0", "0", "-4000", "--moment", "2000", "0", "0"]) == 0
    doubled = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    base = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(doubled["actuator_forces"], 2 * np.array(base["actuator_forces"]))
    np.testing.assert_allclose(doubled["deflection"], 2 * np.array(base["deflection"]))


def test_without_stiffness_there_is_no_compliance_and_text_is_readable(capsys):
    assert main(["statics", "--lengths", "500", "560", "620", "--force", "0", "0", "-100"]) == 0
    text = capsys.readouterr().out
    assert "actuator forces" in text and "m1 actuator l3" in text and "no compliance" in text
    assert main(["statics", "--lengths", "500", "560", "620", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "compliance" not in out and np.all(np.array(out["actuator_forces"]) == 0)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--force", "0", "0"], "--force"),
        (["--force", "0", "0", "nan"], "finite"),
        (["--moment", "0", "x", "0"], "invalid float"),
        (["--lengths", "100", "100", "900"], "cannot be assembled"),
        (["--lengths", "500", "500"], "multiple of 3"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv, needle):
    full = [
        "statics",
        *(argv if "--lengths" in argv else ["--lengths", "500", "560", "620", *argv]),
    ]
    assert main(full) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_bad_loads_in_the_config_exit_2(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SCENE.replace("actuator_stiffness = 2.0e4", "actuator_stiffness = -1.0"))
    assert main(["statics", "--lengths", "500", "560", "620", "--config", str(path)]) == 2
    assert "loads.actuator_stiffness" in capsys.readouterr().err

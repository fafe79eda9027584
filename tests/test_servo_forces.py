"""The servo keeps the actuator force limit: commands' forces by virtual work on the oracle."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import vgt
from vgt.errors import InputError
from vgt.motion.servo import Servo

from tests.support.force_oracle import oracle_forces

RATE = 500.0
LOAD = [0.0, 0.0, -2000.0]


def _scene(force_max: float | None) -> vgt.Scene:
    sc = vgt.paper_example()
    motion = replace(sc.motion, max_velocity=40.0, max_acceleration=200.0)
    loads = vgt.Loads(tip_force=LOAD, actuator_force_max=force_max)
    return replace(sc, obstacles=(), motion=motion, loads=loads)


def _run(scene, target, seconds=2.0):
    servo = Servo(scene, rate_hz=RATE)
    return [servo.step(target) for _ in range(int(seconds * RATE))]


def _max_force(scene, act) -> float:
    return float(np.abs(oracle_forces(scene, act)).max())


def test_a_redundant_arm_reaches_a_target_another_way_within_the_limit():
    free = _scene(1.0e9)
    start = free.start_actuators
    reach = np.full((3, 3), 640.0)  # the stretched arm: a longer lever for the payload
    target = vgt.fk(free, reach).tip
    limit = 0.5 * (_max_force(free, start) + _max_force(free, reach))
    loose = _run(free, target)
    assert _max_force(free, loose[-1].actuators) > limit + 100.0  # the free servo overloads
    scene = _scene(limit)
    cmds = _run(scene, target)
    assert cmds[-1].status == "settled"
    for c in cmds[:: len(cmds) // 6]:
        assert _max_force(scene, c.actuators) <= limit * (1 + 1e-6) + 1e-3
    assert _max_force(scene, cmds[-1].actuators) <= limit * (1 + 1e-6) + 1e-3


def test_a_target_beyond_the_force_limit_is_approached_and_never_overloads():
    free = _scene(1.0e9)
    start = free.start_actuators
    # the fully stretched arm: its tip has only this configuration, beyond the limit
    reach = np.full((3, 3), free.module.actuator_max - 0.01)
    target = vgt.fk(free, reach).tip
    limit = 0.5 * (_max_force(free, start) + _max_force(free, reach))
    # the design: without the limit the servo takes the arm beyond it
    loose = _run(free, target, seconds=3.0)
    assert _max_force(free, loose[-1].actuators) > limit + 100.0
    scene = _scene(limit)
    cmds = _run(scene, target, seconds=3.0)
    margins = np.array([c.force_margin for c in cmds])
    assert margins.min() >= -1e-6 * limit
    assert cmds[-1].status == "blocked" and cmds[-1].tip_error > loose[-1].tip_error + 1.0
    # the oracle on the commands nearest the limit and a few others
    picks = np.unique(np.concatenate([np.argsort(margins)[:6], np.linspace(0, len(cmds) - 1, 5)]))
    for k in picks.astype(int):
        f = _max_force(scene, cmds[k].actuators)
        assert f <= limit * (1 + 1e-6) + 1e-3, (k, f - limit)
        assert cmds[k].force_margin == pytest.approx(limit - f, abs=1e-6 * limit)
    assert margins[-1] < 1e-2 * limit  # it goes as far as the limit lets it
    # the rate limits hold as before
    act = np.array([start, start, *[c.actuators for c in cmds]])
    vel = np.diff(act, axis=0)
    lim = scene.motion
    assert np.abs(vel).max() <= lim.max_velocity / RATE + 1e-9
    assert np.abs(np.diff(vel, axis=0)).max() <= lim.max_acceleration / RATE**2 * (1 + 1e-9)
    assert all(c.acceleration_kept for c in cmds)


def test_without_a_limit_the_commands_carry_no_force_margin():
    sc = replace(_scene(None), loads=vgt.Loads(tip_force=LOAD))
    cmd = Servo(sc, rate_hz=RATE).step(vgt.fk(sc, sc.start_actuators).tip)
    assert cmd.force_margin is None


def test_an_overloaded_start_is_refused_naming_it():
    free = _scene(1.0e9)
    scene = _scene(_max_force(free, free.start_actuators) - 10.0)
    with pytest.raises(InputError, match="start"):
        Servo(scene, rate_hz=RATE)


def test_the_cli_writes_each_commands_force_margin(monkeypatch, capsys, tmp_path):
    import csv
    import io
    import sys

    from vgt.cli import main
    from vgt.motion import csv_columns

    free = _scene(1.0e9)
    limit = _max_force(free, free.start_actuators) + 200.0
    config = tmp_path / "loaded.toml"
    g = free.module
    config.write_text(
        f"[module]\nbatten = {g.batten!r}\nlongeron = {g.longeron!r}\n"
        f"joint_offset = {g.joint_offset!r}\nactuator_min = {g.actuator_min!r}\n"
        f"actuator_max = {g.actuator_max!r}\n[chain]\nmodules = 3\n"
        f"[loads]\ntip_force = {LOAD}\nactuator_force_max = {limit!r}\n",
        encoding="utf-8",
    )
    scene = vgt.load_scene(config)
    tip0 = vgt.fk(scene, scene.start_actuators).tip
    lines = "\n".join(
        " ".join(repr(float(v)) for v in tip0 + np.array([3.0 * k, 0.0, 0.0])) for k in range(5)
    )
    monkeypatch.setattr(sys, "stdin", io.StringIO(lines + "\n"))
    assert main(["servo", "--config", str(config), "--rate", "100"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert rows[0] == [*csv_columns(3, True), "tip_error", "status"]
    col = rows[0].index("force_margin")
    n = scene.n_modules
    for r in rows[1:]:
        act = np.array([float(v) for v in r[1 : 1 + 3 * n]]).reshape(n, 3)
        expect = limit - _max_force(scene, act)
        assert float(r[col]) == pytest.approx(expect, abs=1e-6 * limit)

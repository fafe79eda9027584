"""Load maps: force margin and tip deflection per target, judged on the truss oracle."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pyarrow.parquet as pq
import pytest

import vgt
from vgt.maps.targets import make_targets
from vgt.maps.tasks import column_names, plan_range

from tests.support.force_oracle import oracle_forces
from tests.support.truss_oracle import solve_truss_chain

LOAD = [0.0, 0.0, -2000.0]
LIMIT, STIFFNESS = 9000.0, 2.0e4
BOX = (2300.0, -150.0, -150.0, 2500.0, 150.0, 150.0)


def _scene(loads: bool = True) -> vgt.Scene:
    sc = dataclasses.replace(vgt.paper_example(), obstacles=())
    if not loads:
        return sc
    return dataclasses.replace(
        sc,
        loads=vgt.Loads(tip_force=LOAD, actuator_force_max=LIMIT, actuator_stiffness=STIFFNESS),
    )


def _oracle_deflection(scene, act: np.ndarray, h: float = 1e-2) -> np.ndarray:
    """The tip's displacement when each actuator yields by ``f / k`` (central differences)."""
    g = scene.module
    step = oracle_forces(scene, act) / STIFFNESS
    tips = [
        solve_truss_chain(g.batten, g.longeron, g.joint_offset, act + sign * h * step).nodes[-1]
        for sign in (1.0, -1.0)
    ]
    return (tips[0] - tips[1]) / (2 * h)


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cl = LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its HTTP routes too
        silence_logs=logging.CRITICAL,
    )  # fmt: skip
    cli = Client(cl)
    yield cli
    cli.close()
    cl.close()


def test_a_load_map_records_and_draws_force_margin_and_deflection(client, tmp_path):
    scene = _scene()
    res = vgt.workspace(scene, BOX, samples=6, seed=1, out=tmp_path, client=client, progress=False)
    cols = pq.read_table(tmp_path / "points.parquet").column_names
    at = cols.index("stroke_margin")
    assert cols[at + 1 : at + 3] == ["force_margin", "deflection"]
    assert {"loads_x.png", "loads_y.png", "loads_z.png"} <= {p.name for p in tmp_path.iterdir()}
    ok = np.flatnonzero(res.column("success"))
    assert ok.size >= 2
    n = scene.n_modules
    for j in ok[:3]:
        act = np.array([[res.column(f"l{i + 1}_{k + 1}")[j] for k in range(3)] for i in range(n)])
        margin = LIMIT - np.abs(oracle_forces(scene, act)).max()
        assert res.column("force_margin")[j] == pytest.approx(margin, abs=1e-6 * LIMIT)
        assert margin >= -1e-6 * LIMIT  # the plans keep the limit
        tip = np.linalg.norm(_oracle_deflection(scene, act))
        assert res.column("deflection")[j] == pytest.approx(tip, rel=1e-5)


def test_columns_come_only_with_loads_and_nan_where_undefined():
    targets = make_targets(BOX, samples=2, seed=1)
    plain, _ = plan_range(_scene(False), targets, 0, 2, "default", {}, 1e-3)
    assert "force_margin" not in plain and list(plain) == column_names(3)
    limitless = dataclasses.replace(_scene(False), loads=vgt.Loads(tip_force=LOAD))
    cols, _ = plan_range(limitless, targets, 0, 2, "default", {}, 1e-3)
    assert list(cols) == column_names(3, True)
    assert np.isnan(cols["force_margin"]).all() and np.isnan(cols["deflection"]).all()

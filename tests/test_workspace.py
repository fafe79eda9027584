"""Workspace maps on a real local Dask cluster (2 worker processes, started here).

The rod scene ``ROD`` has a closed-form reachable set. With weights ``k -> 0``
problem (17)'s optimum puts the tip on the target whenever rods can reach it;
the constraints say every rod length is in ``[740, 850]`` (``lsmin <= ls_1 <=
... <= ls_n <= lsmax``), and as the tip is the sum of the rod vectors, which
may be taken in any order, the tips of 3 rods fill the ball of radius
``3 * 850 = 2550`` (``740 < 2 * 850``: the centre too). In ``CAP_BOX`` every
target has ``|S| >= 2500 > 3 * 740``; the cap ``{|S| <= 2550, x >= 2500}`` has
base radius ``sqrt(2550^2 - 2500^2) = 502.5 < 510``, so it lies in the box,
and its volume is ``pi h^2 (3 R - h) / 3`` with ``R = 2550, h = 50``. The
module's stroke [300, 800] is wide enough for every such plan's actuators.
"""

import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import vgt
from vgt import sweep, workspace
from vgt.errors import InputError, RunMismatchError
from vgt.geometry import ModuleGeometry
from vgt.maps.many import plan_many
from vgt.scene import PaperModel, Scene

from tests.support.physical_oracle import independent_check
from tests.support.truss_oracle import solve_truss_chain

ROD = Scene(ModuleGeometry(475.0, 475.0, 82.0, 300.0, 800.0), 3, PaperModel(weights=1e-12))
CAP_BOX = (2500.0, -510.0, -510.0, 2600.0, 510.0, 510.0)
R, H = 2550.0, 50.0
CAP_VOLUME = np.pi * H**2 * (3 * R - H) / 3
SRC = str(Path(vgt.__file__).parents[1])


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    cl = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its HTTP routes too
        silence_logs=logging.CRITICAL,
    )
    client = Client(cl)
    yield cl, client
    client.close()
    cl.close()


def addr(cluster):
    return cluster[0].scheduler_address


def in_ball(res):
    tol = 1e-6 * ROD.module.batten  # the default tip tolerance of a reached target
    return np.linalg.norm(res.points, axis=1) <= R + tol


def test_paper_map_agrees_with_single_plans_and_passes_the_truss_oracle(cluster, tmp_path):
    scene = vgt.paper_example()
    box = (1800.0, -500.0, -500.0, 2700.0, 500.0, 500.0)
    res = workspace(scene, box, samples=60, method="paper", out=tmp_path, scheduler=addr(cluster))
    assert res.n_targets == 60 and len(set(res.column("status"))) >= 2
    g = scene.module
    for row in res.table.to_pylist():
        t = [row["x"], row["y"], row["z"]]
        one = vgt.plan(scene, t, method="paper", solver="fast")
        assert row["status"] == one.status and row["success"] == one.success
        np.testing.assert_allclose([row["tip_x"], row["tip_y"], row["tip_z"]], one.tip, atol=1e-8)
        if row["success"]:
            act = np.array([[row[f"l{i}_{k}"] for k in (1, 2, 3)] for i in (1, 2, 3)])
            sol = solve_truss_chain(g.batten, g.longeron, g.joint_offset, act)
            assert np.linalg.norm(sol.nodes[-1] - one.tip) < 1e-6
            assert np.all(act >= g.actuator_min - 1e-6) and np.all(act <= g.actuator_max + 1e-6)
            ob = scene.obstacles[0]
            assert np.linalg.norm(sol.nodes - ob.center, axis=1).min() >= ob.radius - 1e-6
    # the folder holds what the command's contract says
    cols = pq.read_table(tmp_path / "points.parquet").column_names
    for c in ("x", "y", "z", "status", "success", "tip_error", "min_clearance", "stroke_margin",
              "min_self_clearance"):  # fmt: skip
        assert c in cols
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_targets"] == 60 and summary["resumed"] == 0
    assert summary["n_success"] == res.n_success == summary["counts"].get("converged", 0)
    assert sum(summary["counts"].values()) == 60
    assert summary["cluster"]["workers"] == 2 and summary["volume"]["method"] == "binomial"
    names = {p.name for p in tmp_path.iterdir()}
    assert {"slice_x.png", "slice_y.png", "slice_z.png", "reachable_3d.png"} <= names
    page = (tmp_path / "reachable.html").read_text()
    short = res.column("success") & ~res.column("reached")  # the paper's k: tip short
    shown = {*res.column("status")[~short], *(["converged, tip short"] if short.any() else [])}
    shown.discard("unreachable")  # left out of the page: they would hide the reachable set
    for status in shown:  # the viewer's legend names every status of the map
        assert f'"{status}"' in page


def test_default_map_agrees_with_single_plans_and_its_successes_pass_the_oracle(cluster):
    scene = vgt.paper_example()
    box = (2350.0, -130.0, -20.0, 2470.0, -70.0, 100.0)
    res = workspace(scene, box, step=60.0, scheduler=addr(cluster), batch_size=1)
    assert res.n_targets == 4
    assert res.n_success >= 1
    for row in res.table.to_pylist():
        t = np.array([row["x"], row["y"], row["z"]])
        one = vgt.plan(scene, t)
        assert row["status"] == one.status and row["success"] == one.success
        np.testing.assert_allclose([row["tip_x"], row["tip_y"], row["tip_z"]], one.tip, atol=1e-6)
        if row["success"]:
            act = np.array([[row[f"l{i}_{k}"] for k in (1, 2, 3)] for i in (1, 2, 3)])
            assert independent_check(scene, t, act).passes(scene)
            assert row["min_clearance"] == pytest.approx(one.min_clearance)


def test_a_map_mostly_out_of_reach_names_its_proofs_as_single_plans_do(cluster):
    scene = vgt.paper_example()
    box = (1700.0, -900.0, -900.0, 3000.0, 900.0, 900.0)
    res = workspace(scene, box, samples=24, scheduler=addr(cluster))
    proofs = res.column("proof")
    assert sum(bool(p) for p in proofs) >= 8  # many refused by a proof, no search
    for row in res.table.to_pylist()[::2]:  # a sample of the rows, against single plans
        one = vgt.plan(scene, [row["x"], row["y"], row["z"]])
        assert row["status"] == one.status and row["success"] == one.success
        assert row["proof"] == one.diagnostics.get("proof", "")
        if row["proof"]:
            assert one.diagnostics["planner"] == "proof" and row["status"] == "unreachable"


def test_a_map_of_searched_refusals_gives_each_row_the_status_of_a_single_plan(cluster):
    # the refusal benchmark's box (n = 3, one sphere): reached targets, proved refusals and
    # refusals by the bounded search ("not a proof"); every row against a single vgt.plan,
    # and every success against the truss oracle
    from benchmarks.bench_physical_speed import refusal_box

    scene = refusal_box(3, 1)[0][0]
    big = 3 * (2.0 * scene.module.longeron + scene.module.joint_offset)
    lo, hi = big * np.array([0.55, -0.15, -0.15]), big * np.array([0.9, 0.15, 0.15])
    res = workspace(scene, (*lo, *hi), samples=30, seed=4, scheduler=addr(cluster))
    kinds = set()
    for row in res.table.to_pylist():
        t = np.array([row["x"], row["y"], row["z"]])
        one = vgt.plan(scene, t)
        assert row["status"] == one.status and row["success"] == one.success
        assert row["proof"] == one.diagnostics.get("proof", "")
        kinds.add("reached" if one.success else one.diagnostics["planner"])
        if row["success"]:
            act = np.array([[row[f"l{i}_{k}"] for k in (1, 2, 3)] for i in (1, 2, 3)])
            assert independent_check(scene, t, act).passes(scene)
        elif one.diagnostics["planner"] == "structured":
            assert "not a proof" in one.message
    assert {"reached", "proof", "structured"} <= kinds


def test_a_map_with_reuse_never_loses_a_single_plans_success(cluster, tmp_path):
    # a short iteration budget makes some single plans refuse reachable targets ("not a
    # proof"); warm starts may reach them, and never lose what a single plan reaches
    scene = vgt.paper_example()
    box = (2300.0, -250.0, -250.0, 2550.0, 250.0, 250.0)
    opts = {"max_iter": 4}
    res = workspace(scene, box, samples=24, seed=1, scheduler=addr(cluster), reuse=True,
                    forward_samples=4000, options=opts, out=tmp_path, pictures=False)  # fmt: skip
    assert res.forward is not None and res.forward.n_cells >= 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["reuse"]["n_cells"] == res.forward.n_cells
    assert sum(summary["reuse"]["starts"].values()) == 24
    for row in res.table.to_pylist():
        t = np.array([row["x"], row["y"], row["z"]])
        one = vgt.plan(scene, t, **opts)
        if one.success:
            assert row["success"] and row["start"] == ""
        elif row["start"] in ("forward", "neighbour"):
            assert row["success"]
        else:
            assert row["status"] == one.status and not row["success"]
        if row["success"]:
            act = np.array([[row[f"l{i}_{k}"] for k in (1, 2, 3)] for i in (1, 2, 3)])
            assert independent_check(scene, t, act).passes(scene)


def test_a_point_beyond_any_reach_is_never_reached(cluster):
    scene = vgt.paper_example()
    g = scene.module
    # |O_i - O_{i-1}| = 2 d + s with d = G_1 . U <= |G_1| <= r + N: no tip beyond this
    reach = scene.n_modules * (2 * (g.r + g.N) + g.joint_offset)
    far = (reach + 50, -40.0, -40.0, reach + 150, 40.0, 40.0)
    res = workspace(scene, far, samples=2, scheduler=addr(cluster), batch_size=1)
    assert res.n_reached == 0 and not res.column("success").any()
    rods = workspace(
        ROD,
        (2560.0, -300, -300, 2800, 300, 300),
        samples=3000,
        method="paper",
        scheduler=addr(cluster),
    )
    assert rods.n_reached == 0 and rods.volume.value == 0.0


def test_volume_converges_on_the_closed_form_cap(cluster):
    widths = []
    for n in (1000, 4000, 16000):
        res = workspace(ROD, CAP_BOX, samples=n, seed=3, method="paper", scheduler=addr(cluster))
        np.testing.assert_array_equal(res.column("reached"), in_ball(res))
        v = res.volume
        assert v.low <= CAP_VOLUME <= v.high
        widths.append(v.high - v.low)
    assert widths[1] < 0.6 * widths[0] and widths[2] < 0.6 * widths[1]
    grid_err = []
    for h in (34.0, 17.0):
        res = workspace(ROD, CAP_BOX, step=h, method="paper", scheduler=addr(cluster))
        np.testing.assert_array_equal(res.column("reached"), in_ball(res))
        assert res.volume.low <= CAP_VOLUME <= res.volume.high
        grid_err.append(res.volume.high - res.volume.low)
    assert grid_err[1] < 0.7 * grid_err[0]


RUN = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {src!r})
    from vgt.geometry import ModuleGeometry
    from vgt.scene import PaperModel, Scene
    from vgt import workspace
    scene = Scene(ModuleGeometry(475.0, 475.0, 82.0, 300.0, 800.0), 3, PaperModel(weights=1e-12))
    workspace(scene, {box!r}, samples={n}, method="paper", out={out!r}, scheduler={addr!r},
              batch_size={batch}, progress=False, pictures=False)
    """
)


def parts(folder):
    return sorted((folder / "parts").glob("part-*.parquet"))


def test_a_killed_run_resumes_without_replanning_finished_targets(cluster, tmp_path):
    n = 200_000
    script = RUN.format(
        src=SRC, box=CAP_BOX, n=n, out=str(tmp_path), addr=addr(cluster), batch=2000
    )
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(parts(tmp_path)) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts(tmp_path)}
    done = sum(int(p.name[18:30]) - int(p.name[5:17]) for p in parts(tmp_path))
    assert 0 < done < n and not (tmp_path / "summary.json").exists()
    common = dict(samples=n, method="paper", out=tmp_path, scheduler=addr(cluster))
    with pytest.raises(RunMismatchError, match="resume"):
        workspace(ROD, CAP_BOX, **common, pictures=False)
    with pytest.raises(RunMismatchError) as err:
        workspace(ROD, CAP_BOX, **dict(common, samples=n - 1), resume=True)
    assert err.value.differences == ["targets"]
    res = workspace(ROD, CAP_BOX, **common, resume=True, pictures=False)
    assert res.resumed == done and res.stats.n_planned == n - done
    for p in parts(tmp_path):  # finished parts untouched, new ones disjoint from them
        if p.name in before:
            assert (p.stat().st_ino, p.stat().st_mtime_ns) == before[p.name]
    idx = res.column("target_index")
    np.testing.assert_array_equal(idx, np.arange(n))
    np.testing.assert_array_equal(res.column("reached"), in_ball(res))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["resumed"] == done and summary["n_targets"] == n


def test_a_worker_killed_mid_run_loses_nothing(cluster, tmp_path):
    _, client = cluster
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one():
        deadline = time.monotonic() + 60
        while not parts(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(pids[0], signal.SIGKILL)
        killed.append(time.monotonic())

    n = 200_000
    t = threading.Thread(target=kill_one)
    t.start()
    res = workspace(
        ROD,
        CAP_BOX,
        samples=n,
        method="paper",
        out=tmp_path,
        scheduler=addr(cluster),
        batch_size=2000,
        pictures=False,
    )
    returned = time.monotonic()
    t.join()
    assert killed and killed[0] < returned and res.stats.n_tasks == n // 2000
    np.testing.assert_array_equal(res.column("target_index"), np.arange(n))
    np.testing.assert_array_equal(res.column("reached"), in_ball(res))
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next tests
    assert pids[0] not in client.run(os.getpid).values()


def test_bad_input_is_a_clear_error(cluster):
    scene = vgt.paper_example()
    box = (2300.0, 0.0, 0.0, 2400.0, 10.0, 10.0)
    with pytest.raises(InputError, match="scheduler") as err:
        workspace(scene, box, samples=1, scheduler="tcp://127.0.0.1:9", connect_timeout=2.0)
    assert err.value.value == "tcp://127.0.0.1:9"
    with pytest.raises(InputError, match="workers"):
        workspace(scene, box, samples=1, workers=0)
    with pytest.raises(InputError, match="empty"):
        workspace(scene, (0, 0, 0, 0, 1, 1), step=0.1)
    with pytest.raises(InputError, match="step"):
        workspace(scene, box, step=0.0)
    with pytest.raises(InputError, match="confirm"):
        workspace(scene, (0, 0, 0, 1e4, 1e4, 1e4), step=1.0)
    with pytest.raises(InputError, match="method"):
        workspace(scene, box, samples=1, method="magic")
    boxed = Scene(scene.module, 3, obstacles=(vgt.Box([0, 0, 0], [1, 1, 1]),))
    with pytest.raises(InputError, match="spheres only"):
        workspace(boxed, box, samples=1, method="paper")
    with pytest.raises(InputError, match="unknown option"):
        workspace(scene, box, samples=1, options={"max_iters": 3})


def test_sweep_maps_every_design(cluster, tmp_path):
    paper_stroke = (
        vgt.paper_example().module.actuator_min,
        vgt.paper_example().module.actuator_max,
    )
    res = sweep(
        ROD,
        {"modules": [2, 3], "stroke": [(300.0, 800.0), paper_stroke]},
        CAP_BOX,
        samples=3000,
        method="paper",
        out=tmp_path,
        scheduler=addr(cluster),
    )
    rows = {(r["modules"], r["actuator_min"]): r for r in res.rows}
    assert len(rows) == 4
    for lo in (300.0, paper_stroke[0]):
        assert rows[(2, lo)]["volume"] == 0.0  # 2 * 850 < 2500: nothing in the box
    wide = rows[(3, 300.0)]
    assert wide["volume_low"] <= CAP_VOLUME <= wide["volume_high"]
    narrow = rows[(3, paper_stroke[0])]
    assert narrow["n_reached"] < wide["n_reached"]  # the real stroke cuts the rod ball
    assert narrow["stroke_margin_min"] >= -1e-6
    table = pq.read_table(tmp_path / "sweep.parquet").to_pylist()
    assert [r["volume"] for r in table] == [r["volume"] for r in res.rows]
    for name in ("sweep_volume.png", "sweep_clearance.png", "sweep_stroke_margin.png"):
        assert (tmp_path / name).stat().st_size > 1000
    with pytest.raises(InputError, match="unknown parameter"):
        sweep(ROD, {"colour": [1]}, CAP_BOX, samples=10)
    with pytest.raises(InputError, match="not a valid module"):
        sweep(ROD, {"longeron": [100.0]}, CAP_BOX, samples=10)


def test_plan_many_runs_on_the_engine_and_matches_single_plans(cluster):
    scene = vgt.paper_example()
    rng = np.random.default_rng(4)
    targets = np.array([2400.0, -80.0, 90.0]) + rng.uniform(-300, 300, (7, 3))
    seen = []
    res = plan_many(
        scene,
        targets,
        "paper",
        scheduler=addr(cluster),
        solver="fast",
        progress=lambda d, t: seen.append((d, t)),
    )
    assert seen[-1] == (7, 7) and len(res) == 7
    for t, r in zip(targets, res, strict=True):
        one = vgt.plan(scene, t, method="paper", solver="fast")
        assert r.status == one.status
        np.testing.assert_allclose(r.target, t)
        np.testing.assert_allclose(r.tip, one.tip, atol=1e-9)
    d = plan_many(scene, targets[:3], scheduler=addr(cluster), batch=1)
    local = plan_many(scene, targets[:3], workers=1)
    assert [r.status for r in d] == [r.status for r in local]
    for a, b in zip(d, local, strict=True):
        np.testing.assert_allclose(a.tip, b.tip, atol=1e-9)
    with pytest.raises(InputError, match="workers"):
        plan_many(scene, targets, workers=0)
    with pytest.raises(InputError, match="targets"):
        plan_many(scene, [1.0, 2.0, 3.0])


def test_the_embedded_cluster_takes_a_free_port_when_8787_is_held():
    """A second map on the machine (8787 held by another) starts with no port warning."""
    import socket
    import warnings

    from vgt.maps.engine import dask_client

    held = socket.socket()
    try:
        held.bind(("127.0.0.1", 8787))
        held.listen()
    except OSError:
        pass  # already held by someone else: the condition under test holds anyway
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with dask_client(workers=1) as (client, info):
                address = client.scheduler.address
                assert address.startswith("tcp://127.0.0.1:"), info
                assert client.submit(sum, [1, 2]).result() == 3
    finally:
        held.close()

"""``vgt workspace`` and ``vgt sweep`` end to end (a local Dask cluster started here)."""

import json
import logging

import pytest

from vgt.cli import main

ROD_TOML = """
[module]
batten = 475.0
longeron = 475.0
joint_offset = 82.0
actuator_min = 300.0
actuator_max = 800.0

[chain]
modules = 3

[paper]
weights = 1e-12
"""
BOX = ["--box", "2500", "-510", "-510", "2600", "510", "510"]


@pytest.fixture(scope="module")
def address():
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its HTTP routes too
        silence_logs=logging.CRITICAL,
    ) as cl:
        yield cl.scheduler_address


@pytest.fixture
def rod(tmp_path):
    p = tmp_path / "rod.toml"
    p.write_text(ROD_TOML)
    return str(p)


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vgt: error:")
    return err[0]


def test_workspace_command_writes_the_map_and_prints_its_summary(address, rod, tmp_path, capsys):
    out = tmp_path / "map"
    args = [
        "workspace",
        *BOX,
        "--samples",
        "2000",
        "--method",
        "paper",
        "--config",
        rod,
        "--out",
        str(out),
        "--scheduler",
        address,
        "--json",
        "--quiet",
    ]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("n_targets", "n_success", "counts", "volume", "cluster", "resumed"):
        assert key in summary
    assert summary["n_targets"] == 2000 and summary["resumed"] == 0
    assert summary["cluster"]["scheduler"] == address
    assert summary == json.loads((out / "summary.json").read_text())
    assert (out / "points.parquet").exists() and (out / "slice_z.png").exists()
    assert main([*args, "--resume"]) == 0  # a finished run resumed: everything reused
    assert json.loads(capsys.readouterr().out)["resumed"] == 2000
    assert main(args) == 2
    assert "resume" in one_error_line(capsys)
    assert main([*args[:-2], "--seed", "1", "--resume", "--json"]) == 2
    assert "another targets" in one_error_line(capsys)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--box", "0", "0", "0", "0", "1", "1", "--step", "0.1"], "empty"),
        ([*BOX, "--step", "0"], "step"),
        ([*BOX, "--step", "-5"], "step"),
        ([*BOX, "--step", "nan"], "finite"),
        ([*BOX, "--step", "10", "--samples", "5"], "exactly one"),
        ([*BOX], "exactly one"),
        (["--box", "0", "0", "0", "1e4", "1e4", "1e4", "--step", "1"], "--yes"),
        ([*BOX, "--samples", "5", "--method", "magic"], "method"),
        ([*BOX, "--samples", "5", "--workers", "0"], "workers"),
        (
            [*BOX, "--samples", "5", "--scheduler", "tcp://127.0.0.1:9", "--timeout", "2"],
            "scheduler",
        ),
        ([*BOX, "--samples", "5", "--reuse", "--method", "paper"], "reuse"),
        ([*BOX, "--samples", "5", "--reuse", "--forward-samples", "-3"], "forward_samples"),
        ([*BOX, "--samples", "5", "--forward-samples", "100"], "--reuse"),
    ],
)
def test_workspace_bad_input_is_one_line_exit_2(extra, fragment, tmp_path, capsys):
    assert main(["workspace", *extra, "--out", str(tmp_path / "o")]) == 2
    assert fragment in one_error_line(capsys)


def test_workspace_reuse_flag_writes_the_start_column_and_the_reuse_summary(
    address, tmp_path, capsys
):
    out = tmp_path / "map"
    args = ["workspace", "--box", "2300", "-250", "-250", "2550", "250", "250",
            "--samples", "4", "--reuse", "--forward-samples", "2000", "--out", str(out),
            "--scheduler", address, "--quiet", "--no-pictures"]  # fmt: skip
    assert main([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    reuse = summary["reuse"]
    assert reuse["n_samples"] == 2000 and reuse["n_cells"] >= 1
    assert sum(reuse["starts"].values()) == summary["n_targets"] == 4
    import pyarrow.parquet as pq

    table = pq.read_table(out / "points.parquet")
    assert "start" in table.column_names
    assert main([*args[:-2], "--no-pictures"]) == 2  # a finished run and no --resume
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    assert "reuse    : forward map" in capsys.readouterr().out


def test_sweep_command(address, rod, tmp_path, capsys):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        "--param",
        "modules=2,3",
        "--param",
        "stroke=300:800,493.0157:665.207",
        *BOX,
        "--samples",
        "1000",
        "--method",
        "paper",
        "--config",
        rod,
        "--out",
        str(out),
        "--scheduler",
        address,
        "--json",
        "--quiet",
        "--no-pictures",
    ]
    assert main(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [(r["modules"], r["actuator_min"]) for r in rows] == [
        (2, 300.0),
        (2, 493.0157),
        (3, 300.0),
        (3, 493.0157),
    ]
    assert rows[0]["volume"] == 0.0 and rows[0]["clearance_min"] is None
    assert rows[2]["n_reached"] > rows[3]["n_reached"] > 0
    assert (out / "sweep.csv").read_text().count("\n") == 5
    for bad, fragment in [
        ("colour=1", "unknown parameter"),
        ("modules=x", "integer"),
        ("stroke=1", "MIN:MAX"),
        ("batten", "NAME="),
    ]:
        assert main(["sweep", "--param", bad, *BOX, "--samples", "5", "--out", str(out)]) == 2
        assert fragment in one_error_line(capsys)

"""`batch --executor dask`: the same summary from a Dask cluster as from local processes."""

from __future__ import annotations

import json

import pytest

from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.settings import DEFAULTS

from tests.support import BATCH as DATA

ENV = {"COLUMNS": "120", "NO_COLOR": "1"}
KEEP = ("spec", "status", "M", "gamma", "gamma_bound", "gap", "failed", "stable",
        "iterations", "design_status")


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


def strip(summary):
    return [{k: s.get(k) for k in KEEP} for s in summary["specs"]]


def test_dask_summary_equals_local(tmp_path):
    from distributed import LocalCluster

    r = run("batch", DATA, "--out", tmp_path / "local", "--jobs", 1, "--summary",
            tmp_path / "local.json", "-q")
    assert r.exit_code == 1                     # the folder holds a failing and an invalid spec
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        r = run("batch", DATA, "--out", tmp_path / "dask", "--executor", "dask",
                "--scheduler", cluster.scheduler_address, "--summary", tmp_path / "dask.json",
                "--junit", tmp_path / "dask.xml", "-q")
    assert r.exit_code == 1, r.output
    local = json.loads((tmp_path / "local.json").read_text())
    dask = json.loads((tmp_path / "dask.json").read_text())
    assert dask["executor"] == "dask" and local["executor"] == "local"
    assert strip(dask) == strip(local)
    assert (tmp_path / "dask" / "passing.npz").exists()
    assert (tmp_path / "dask.xml").exists()


def test_dask_option_errors(tmp_path):
    r = run("batch", DATA, "--executor", "dask")
    assert r.exit_code == 2 and "--scheduler" in r.stderr
    r = run("batch", DATA, "--executor", "ray")
    assert r.exit_code == 2 and "--executor: expected one of local, dask" in r.stderr
    r = run("batch", DATA, "--scheduler", "tcp://127.0.0.1:1")
    assert r.exit_code == 2 and "goes with --executor dask" in r.stderr
    # a closed port, given up after numerics.dask_connect_timeout (1 s here, not 10)
    from mrdesign.batch import run_batch
    from mrdesign.cluster import ExecutorError

    with pytest.raises(ExecutorError, match="cannot connect") as exc:
        run_batch(DATA, tmp_path / "o", executor="dask", scheduler="tcp://127.0.0.1:1",
                  settings=DEFAULTS.replace(numerics={"dask_connect_timeout": "1s"}))
    assert exc.value.exit_code == 2
    assert not (tmp_path / "o").exists()


def test_multi_start_specs_design_inside_dask_workers(tmp_path):
    """A Dask worker process is daemonic and cannot start the starts' processes: a two-start
    spec then runs its starts one after the other in the worker, with the same γ as the local
    executor (to 1e-9) and every start reported; a one-start spec beside it too."""
    from distributed import LocalCluster

    from tests.support import SPECS

    folder = tmp_path / "specs"
    folder.mkdir()
    for name in ("lateral.yaml", "single-rate.yaml"):             # 2 starts, 1 start
        (folder / name).write_text((SPECS / name).read_text())
    r = run("batch", folder, "--out", tmp_path / "local", "--jobs", 1, "--summary",
            tmp_path / "local.json", "-q")
    assert r.exit_code == 0, r.output
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        r = run("batch", folder, "--out", tmp_path / "dask", "--executor", "dask",
                "--scheduler", cluster.scheduler_address, "--summary", tmp_path / "dask.json",
                "-q")
    assert r.exit_code == 0, r.output
    local = json.loads((tmp_path / "local.json").read_text())["specs"]
    dask = json.loads((tmp_path / "dask.json").read_text())["specs"]
    assert [s["status"] for s in dask] == ["passed", "passed"]
    for a, b in zip(local, dask):
        assert a["spec"] == b["spec"] and b["gamma"] == pytest.approx(a["gamma"], rel=1e-9)
    starts = json.loads((tmp_path / "dask" / "lateral.json").read_text())["starts"]
    assert starts["requested"] == 2 and len(starts["runs"]) == 2
    assert all(run["gamma"] is not None for run in starts["runs"])

"""`mrdesign batch`: statuses, JUnit XML, summary JSON, determinism across --jobs."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest
from typer.testing import CliRunner

from mrdesign.cli import app
from tests.support import BATCH

runner = CliRunner()
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}
DATA = BATCH


def run(*args):
    return runner.invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module")
def batch_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    out = {}
    for jobs in (1, 2):
        r = run("batch", DATA, "--out", d / f"out{jobs}", "--jobs", jobs, "--junit",
                d / f"j{jobs}.xml", "--summary", d / f"s{jobs}.json")
        out[jobs] = (r, json.loads((d / f"s{jobs}.json").read_text()), d / f"j{jobs}.xml",
                     d / f"out{jobs}")
    return out


def test_exit_code_and_statuses(batch_runs):
    r, summary, _, outdir = batch_runs[2]
    assert r.exit_code == 1
    status = {s["spec"]: s["status"] for s in summary["specs"]}
    assert status == {"invalid.yaml": "error", "nested/too-low.yaml": "failed",
                      "passing.yaml": "passed"}
    assert (summary["passed"], summary["failed"], summary["error"]) == (1, 1, 1)
    assert (outdir / "passing.npz").exists() and (outdir / "nested" / "too-low.json").exists()
    assert "1 passed, 1 failed, 1 error" in r.stdout


def test_junit_xml(batch_runs):
    _, _, junit, _ = batch_runs[2]
    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite"
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "1", "1")
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert set(cases) == {"invalid.yaml", "nested/too-low.yaml", "passing.yaml"}
    assert cases["passing.yaml"].find("failure") is None
    assert cases["passing.yaml"].find("error") is None
    fail = cases["nested/too-low.yaml"].find("failure")
    assert "expect.gamma_max" in fail.get("message")
    err = cases["invalid.yaml"].find("error")
    assert "sensors[0].period" in err.text and "desing" in err.text


def test_jobs_1_and_2_give_the_same_summary(batch_runs):
    def strip(summary):
        keep = ("spec", "status", "M", "gamma", "gamma_bound", "gap", "failed", "stable")
        return [{k: s.get(k) for k in keep} for s in summary["specs"]]
    assert strip(batch_runs[1][1]) == strip(batch_runs[2][1])


def test_jobs_1_and_2_write_the_same_gains(batch_runs):
    import numpy as np
    out1, out2 = batch_runs[1][3], batch_runs[2][3]
    files = sorted(p.relative_to(out1) for p in out1.rglob("*.npz"))
    assert files and files == sorted(p.relative_to(out2) for p in out2.rglob("*.npz"))
    for f in files:
        with np.load(out1 / f, allow_pickle=False) as a, np.load(out2 / f, allow_pickle=False) as b:
            for key in ("F", "L", "gamma", "gamma_history"):
                np.testing.assert_allclose(a[key], b[key], rtol=1e-9, atol=1e-12)


def test_spec_without_expect_passes_when_stable(tmp_path):
    (tmp_path / "a.yaml").write_text((DATA / "passing.yaml").read_text()
                                     .replace("expect: {stable: true, gamma_max: 100}\n", ""))
    r = run("batch", tmp_path, "--out", tmp_path / "o", "-j", "1")
    assert r.exit_code == 0 and "1 passed, 0 failed, 0 errors" in r.stdout
    q = run("batch", tmp_path, "--out", tmp_path / "q", "-j", "1", "-q")
    assert q.exit_code == 0 and q.stdout == "" and q.stderr == ""
    j = run("batch", tmp_path, "--out", tmp_path / "j", "-j", "1", "--json")
    summary = json.loads(j.stdout)
    assert j.exit_code == 0 and summary["passed"] == 1 and summary["ok"]


def test_bad_options_and_empty_folder(tmp_path):
    assert run("batch", tmp_path).exit_code == 2                    # no spec inside
    r = run("batch", tmp_path / "missing")
    assert r.exit_code == 2 and "folder not found" in r.stderr
    assert run("batch", DATA, "--jobs", "0").exit_code == 2


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_writes_the_summary_of_the_finished_specs(tmp_path, jobs):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) during batch, one
    spec in this process (-j 1) or in workers (-j 2): exit 130, no traceback, the batch stops
    (the spec after the running one is not started), the interrupted spec leaves no file, and
    the JSON and JUnit summaries of the specs that finished are written."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    import yaml

    from tests.support import SPECS

    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "fast.yml").write_text((SPECS / "single-rate.yaml").read_text())
    slow = yaml.safe_load((SPECS / "paper.yaml").read_text())
    slow["design"]["iterations"] = 100000
    (folder / "slow.yaml").write_text(yaml.safe_dump(slow))
    (folder / "zlast.yaml").write_text(yaml.safe_dump(slow))
    proc = subprocess.Popen(
        [sys.executable, "-m", "mrdesign.cli", "batch", str(folder), "-j", jobs, "--quiet",
         "--out", str(tmp_path / "out"), "--summary", str(tmp_path / "s.json"),
         "--junit", str(tmp_path / "s.xml")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / "out" / "fast.json").exists():
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert b"Traceback" not in err and b"interrupted" in err
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["interrupted"] and not summary["ok"]
    assert [r["spec"] for r in summary["specs"]] == ["fast.yml"]
    assert summary["specs"][0]["status"] == "passed" and summary["requested"] == 3
    assert b"fast.yml" in (tmp_path / "s.xml").read_bytes()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["fast.json", "fast.npz"]


def test_yml_specs_are_found_and_an_ill_posed_schedule_is_an_error(tmp_path):
    """batch finds .yml as well as .yaml specs; a schedule that hides an unstable mode is
    bad input there too (status error, 'invalid spec'), as synth's exit 2 says."""
    from tests.support import DATA, SPECS

    folder = tmp_path / "f"
    folder.mkdir()
    (folder / "ok.yml").write_text((SPECS / "single-rate.yaml").read_text())
    (folder / "ill.yaml").write_text((DATA / "bad" / "48-schedule-hides-a-mode.yaml")
                                     .read_text())
    r = run("batch", folder, "--out", tmp_path / "o", "--summary", tmp_path / "s.json", "-j", "1")
    assert r.exit_code == 1
    import json

    recs = {x["spec"]: x for x in json.loads((tmp_path / "s.json").read_text())["specs"]}
    assert recs["ok.yml"]["status"] == "passed"
    assert recs["ill.yaml"]["status"] == "error"
    assert any("invalid spec" in m for m in recs["ill.yaml"]["messages"])


def test_the_live_table_shows_as_many_specs_running_as_there_are_workers(tmp_path):
    from mrdesign.batch import pending_states, run_batch
    rels = ["a.yaml", "b.yaml", "c.yaml", "d.yaml"]
    assert pending_states(rels, set(), 2) == {"a.yaml": "running", "b.yaml": "running",
                                              "c.yaml": "queued", "d.yaml": "queued"}
    assert pending_states(rels, {"a.yaml"}, 2) == {"b.yaml": "running", "c.yaml": "running",
                                                   "d.yaml": "queued"}
    assert set(pending_states(rels, {"c.yaml"}, None).values()) == {"submitted"}
    for name in ("x", "y", "z"):                    # refused specs: no design runs
        (tmp_path / f"{name}.yaml").write_text("plant: 1\n")
    seen = []
    for jobs, slots in ((1, 1), (2, 2), (8, 3)):
        run_batch(tmp_path, tmp_path / "out", jobs, on_start=lambda r, s: seen.append((r, s)))
        assert seen[-1] == (["x.yaml", "y.yaml", "z.yaml"], slots)

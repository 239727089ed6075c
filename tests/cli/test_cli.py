"""End-to-end: the real CLI on files, its exit codes, messages and output files."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mrdesign.cli import app
from mrdesign.io.results import NPZ_KEYS

from tests.support import SPECS

runner = CliRunner()
ENV = {"COLUMNS": "120", "NO_COLOR": "1"}


def run(*args):
    return runner.invoke(app, [str(a) for a in args], env=ENV)


def write_spec(tmp_path, mutate=None, name="s.yaml"):
    data = yaml.safe_load((SPECS / "paper.yaml").read_text())
    if mutate:
        mutate(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth")
    r = run("synth", SPECS / "paper.yaml", "--out", d / "paper", "-n", "2", "--json")
    return r, d


def test_synth_writes_the_contract_files(short_run):
    r, d = short_run
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    with np.load(d / "paper.npz", allow_pickle=False) as z:
        assert set(z.files) == set(NPZ_KEYS)
        assert z["F"].shape == (12, 2, 3) and z["L"].shape == (12, 3, 2)
        assert z["E1k"].shape == (12, 3, 6) and z["E2k"].shape == (12, 3, 4)
        assert z["S"].shape == (12, 2) and z["T"].shape == (12, 2)
        assert z["gamma_history"].shape == (3,)
        assert float(z["gamma"]) == pytest.approx(doc["gamma"], rel=1e-15)
        assert str(z["spec_yaml"]) == (SPECS / "paper.yaml").read_text()
    on_disk = json.loads((d / "paper.json").read_text())
    assert on_disk["gamma"] == doc["gamma"]
    assert on_disk["stability"]["stable"] is True
    assert on_disk["verification"]["verified"] is True
    assert on_disk["iterations"] == 2 and len(on_disk["gamma_history"]) == 3
    assert on_disk["spec"]["sha256"] and on_disk["mrdesign_version"]
    assert set(on_disk["timings"]) >= {"total_s", "iterations_s"}
    assert on_disk["schedule"]["sensors"]["y1"] == [1, 3, 5, 7, 9, 11]
    assert not list(d.glob(".*.tmp"))


def test_summary_on_screen(tmp_path):
    r = run("synth", SPECS / "paper.yaml", "--out", tmp_path / "p", "-n", "1")
    assert r.exit_code == 0
    for words in ("γ (certified", "lifted H∞ norm", "stable", "wrote npz", "p.json"):
        assert words in r.stdout


def test_the_period_and_a_simulation_are_given_in_seconds_when_the_spec_has_a_sample_time(
        tmp_path):
    r = run("synth", SPECS / "paper.yaml", "--out", tmp_path / "p", "-n", "1", "--no-bound")
    assert "M = 12 steps" in r.stdout and "ρ(Φ) per period" in r.stdout
    r = run("synth", SPECS / "lateral.yaml", "--out", tmp_path / "l", "-n", "1", "--no-bound")
    assert r.exit_code == 0, r.output
    assert "M = 2 (0.1 s)" in r.stdout                   # 2 steps of 0.05 s
    r = run("simulate", tmp_path / "l.npz", "--steps", "300")
    assert r.exit_code == 0 and "over 300 steps (15 s)" in r.stdout
    r = run("simulate", tmp_path / "p.npz", "--steps", "300")
    assert "over 300 steps (seed" in r.stdout


def test_default_prefix_is_spec_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(SPECS / "paper.yaml", tmp_path / "mine.yaml")
    r = run("synth", "mine.yaml", "-n", "0", "-q")
    assert r.exit_code == 0 and r.stdout == ""
    assert (tmp_path / "mine.npz").exists() and (tmp_path / "mine.json").exists()


@pytest.mark.parametrize("mutate, path", [
    (lambda d: d["plant"].update(B=[[1, 2], [3, 4]]), "plant.B"),
    (lambda d: d["plant"]["A"][0].__setitem__(1, "abc"), "plant.A[0][1]"),
    (lambda d: d["plant"]["A"][0].__setitem__(1, float("nan")), "plant.A[0][1]"),
    (lambda d: d["plant"]["B"][1].__setitem__(0, float("-inf")), "plant.B[1][0]"),
    (lambda d: d["sensors"].pop(), "sensors"),
    (lambda d: d["actuators"].append({"period": 2}), "actuators"),
    (lambda d: d["sensors"][0].update(period=0), "sensors[0].period"),
    (lambda d: d["sensors"][0].update(offset=5), "sensors[0].offset"),
    (lambda d: d["actuators"].__setitem__(0, {"pattern": []}), "actuators[0].pattern"),
    (lambda d: d["actuators"].__setitem__(0, {"pattern": [1, 3]}), "actuators[0].pattern[1]"),
    (lambda d: d["actuators"].__setitem__(0, {"pattern": [0, 0]}), "actuators[0].pattern"),
    (lambda d: d.update(desgn={}), "desgn"),
    (lambda d: d["sensors"].__setitem__(0, {"period": 1009}) or
     d["sensors"].__setitem__(1, {"period": 1013}), "sensors/actuators"),
])
def test_bad_spec_exit_2_names_path_writes_nothing(tmp_path, mutate, path):
    spec = write_spec(tmp_path, mutate)
    r = run("synth", spec, "--out", tmp_path / "out")
    assert r.exit_code == 2
    assert f"{path}:" in r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert not list(tmp_path.glob("out*")) and not list(tmp_path.glob(".*"))


def _previous(tmp_path):
    good = run("synth", SPECS / "paper.yaml", "--out", tmp_path / "res", "-n", "0", "-q")
    assert good.exit_code == 0
    return (tmp_path / "res.npz").read_bytes(), (tmp_path / "res.json").read_bytes()


def _unchanged(tmp_path, before):
    assert (tmp_path / "res.npz").read_bytes() == before[0]
    assert (tmp_path / "res.json").read_bytes() == before[1]
    assert not list(tmp_path.glob(".*.tmp"))


def test_undetectable_schedule_refused_before_any_lmi(tmp_path):
    """An unstable mode invisible to every sensor: exit 2 naming the mode and the channels."""
    before = _previous(tmp_path)

    def undetectable(d):
        d["plant"]["A"] = [[1.5, 0, 0], [0, 0.5, 0], [0, 0, 0.4]]
        d["plant"]["C"] = [[0, 1, 0], [0, 0, 1]]
    r = run("synth", write_spec(tmp_path, undetectable), "--out", tmp_path / "res")
    assert r.exit_code == 2
    assert "sensors: the unstable mode" in r.stderr and "|λ|^(1/M) = 1.5" in r.stderr
    assert "y1 (period 2, offset 1)" in r.stderr
    _unchanged(tmp_path, before)


def test_unreachable_mode_refused(tmp_path):
    def unreachable(d):
        d["plant"]["A"] = [[1.3, 0, 0], [0, 0.5, 0], [0, 0, 0.4]]
        d["plant"]["B"] = [[0, 0], [1, 0], [0, 1]]
    r = run("synth", write_spec(tmp_path, unreachable), "--out", tmp_path / "o")
    assert r.exit_code == 2 and "actuators: the unstable mode" in r.stderr
    assert "u2 (period 3, offset 0)" in r.stderr


def test_solver_failure_exit_1_keeps_previous_results(tmp_path, monkeypatch):
    before = _previous(tmp_path)
    import mrdesign.solvers.conic as conic
    monkeypatch.setattr(conic.ClarabelBackend, "solve", lambda self: "numerical_error")
    r = run("synth", SPECS / "paper.yaml", "--out", tmp_path / "res")
    assert r.exit_code == 1
    assert "error:" in r.stderr and "numerical_error" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    _unchanged(tmp_path, before)


def test_check_expectations(tmp_path):
    spec = write_spec(tmp_path, lambda d: d["expect"].update(gamma_max=1.0))
    r = run("synth", spec, "--out", tmp_path / "o", "-n", "1", "--check", "-q")
    assert r.exit_code == 1 and "expect.gamma_max" in r.stderr
    assert "expect.gap_max" in r.stderr   # one iteration is far from the bound
    spec = write_spec(tmp_path, lambda d: d.update(expect={"gamma_max": 100.0, "stable": True}),
                      "ok.yaml")
    r = run("synth", spec, "--out", tmp_path / "o2", "-n", "1", "--check")
    assert r.exit_code == 0 and "expectations met" in r.stdout


def test_synth_json_carries_the_check(tmp_path):
    spec = write_spec(tmp_path, lambda d: d.update(expect={"gamma_max": 1.0, "stable": True}))
    r = run("synth", spec, "--out", tmp_path / "o", "-n", "1", "--check", "--json")
    assert r.exit_code == 1
    check = json.loads(r.stdout)["check"]
    assert check["passed"] is False and check["checked"] == 2
    assert len(check["failed"]) == 1 and "expect.gamma_max" in check["failed"][0]
    r = run("synth", spec, "--out", tmp_path / "o", "-n", "1", "--json")
    assert "check" not in json.loads(r.stdout)


def test_help_and_version():
    r = run("--help")
    assert r.exit_code == 0 and "synth" in r.stdout
    r = run("synth", "--help")
    assert r.exit_code == 0 and "--iterations" in r.stdout and "Algorithm 1" in r.stdout
    r = run("--version")
    assert r.exit_code == 0 and r.stdout.startswith("mrdesign ")


def test_bad_option_exit_2(tmp_path):
    r = run("synth", SPECS / "paper.yaml", "-n", "-3")
    assert r.exit_code == 2


def test_json_never_holds_inf_or_nan(paper_result, tmp_path):
    """A design whose certificate failed has inf/NaN inside; its JSON must still be valid."""
    import dataclasses

    from mrdesign.checks.verify import Certificate
    from mrdesign.io.results import json_safe, write_design

    bad = Certificate(gamma=float("inf"), lmi_max_eigenvalue=float("inf"),
                      P_min_eigenvalue=float("-inf"), status="numerical_error")
    r = dataclasses.replace(paper_result, verification=dataclasses.replace(
        paper_result.verification, certificate=bad))
    _, js, doc = write_design(r, tmp_path / "x")
    on_disk = json.loads(js.read_text())
    assert on_disk["verification"]["certificate"]["lmi_max_eigenvalue"] is None
    assert on_disk["verification"]["verified"] is False and on_disk["ok"] is False
    assert json_safe({"a": [float("nan"), 1.0, np.float64(2.0)]}) == {"a": [None, 1.0, 2.0]}


def test_ctrl_c_stops_cleanly(tmp_path):
    """SIGINT during Algorithm 1: exit 130, the iterates so far verified and written beside
    (never over) the previous results."""
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "r.npz").write_bytes(b"old npz")
    (tmp_path / "r.json").write_text("old json")
    proc = subprocess.Popen([sys.executable, "-m", "mrdesign.cli", "synth",
                             str(SPECS / "paper.yaml"), "--out", str(tmp_path / "r"), "-q",
                             "--iterations", "5000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            # SIGINT at its default in the child: a suite started in the
                            # background of a non-interactive shell inherits it ignored, and
                            # Python then installs no KeyboardInterrupt handler
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(5)  # imports, initial gains and some of the (many) iterations
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert b"interrupted" in stderr and b"Traceback" not in stderr
    assert (tmp_path / "r.npz").read_bytes() == b"old npz"
    assert (tmp_path / "r.json").read_text() == "old json"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "r.interrupted.json", "r.interrupted.npz", "r.json", "r.npz"]
    assert b"r.interrupted.npz" in stderr
    doc = json.loads((tmp_path / "r.interrupted.json").read_text())
    assert doc["status"] == "interrupted" and doc["ok"]
    history = doc["gamma_history"]
    assert 1 <= len(history) < 5001
    assert all(b <= a * (1 + 1e-7) for a, b in zip(history, history[1:]))
    assert doc["gamma"] == pytest.approx(history[-1], rel=1e-5)


def test_an_interrupt_inside_an_iteration_keeps_the_iterations_before_it(tmp_path,
                                                                          monkeypatch):
    """Ctrl-C inside Problem 1 of iteration 3: iterations 0-2 are verified and written."""
    from mrdesign.design.run import Run
    real, calls = Run.propose, []

    def propose(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)
    monkeypatch.setattr(Run, "propose", propose)
    r = run("synth", SPECS / "paper.yaml", "--out", tmp_path / "p", "--json")
    assert r.exit_code == 130, r.stderr
    assert "interrupted during iteration 3 of 60" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["status"] == "interrupted" and len(doc["gamma_history"]) == 3
    assert doc["ok"] and "gamma_bound" not in doc
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.interrupted.json",
                                                          "p.interrupted.npz"]


def test_version_and_shell_completion():
    """--version, and Typer's completion: the script, and live completion of commands and
    of --to's choices (what the shell calls on TAB)."""
    import os
    import subprocess
    import sys

    import mrdesign

    r = run("--version")
    assert r.exit_code == 0 and r.stdout.strip() == f"mrdesign {mrdesign.__version__}"
    from pathlib import Path
    exe = [str(Path(sys.executable).with_name("mrdesign"))]       # the installed script
    script = subprocess.run(exe + ["--show-completion", "bash"], capture_output=True, text=True,
                            env={**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"})
    assert script.returncode == 0 and "_mrdesign_completion" in script.stdout

    def complete(words, cword):
        env = {**os.environ, "_MRDESIGN_COMPLETE": "complete_bash", "COMP_WORDS": words,
               "COMP_CWORD": str(cword)}
        return subprocess.run(exe, capture_output=True, text=True, env=env).stdout.split()

    assert complete("mrdesign sy", 1) == ["synth"]
    assert complete("mrdesign export x.npz --to ", 4) == ["mat", "control", "json", "c",
                                                          "python"]


def test_console_entry_flushes_and_keeps_exit_codes(tmp_path):
    """`mrdesign` (cli.run) exits at once after app(): the exit codes are app's, and what was
    written to stdout arrives whole through a pipe (the JSON of a design parses)."""
    import subprocess
    import sys

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mrdesign.cli", *args],
                              capture_output=True, text=True, timeout=300)

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.strip().startswith("mrdesign ")
    r = cli("analyze", "--gains", str(tmp_path / "missing.npz"))
    assert r.returncode == 2 and "error:" in r.stderr and "Traceback" not in r.stderr
    r = cli("synth", str(SPECS / "single-rate.yaml"), "--json", "--no-bound",
            "--iterations", "1", "--out", str(tmp_path / "d"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["iterations"] == 1
    assert (tmp_path / "d.npz").exists() and (tmp_path / "d.json").exists()


def test_console_entry_maps_exit_values(monkeypatch, capsys):
    from mrdesign import cli

    codes = []
    monkeypatch.setattr(cli.os, "_exit", codes.append)
    for value, want in ((None, 0), (3, 3), ("a message", 1)):
        def fake_app(value=value):
            raise SystemExit(value)
        monkeypatch.setattr(cli, "app", fake_app)
        cli.run()
        assert codes[-1] == want
    assert "a message" in capsys.readouterr().err


def test_progress_bar_names_the_phase_after_the_iterations():
    """On a terminal the bar reads 'Algorithm 1', then the phase synth reports
    ('verifying', 'optimality bound'); off a terminal it is disabled and phase() is a no-op."""
    from mrdesign.cli.common import ProgressBar

    bar = ProgressBar(True, 3)
    assert bar.progress.tasks[0].description == "Algorithm 1"
    bar(3, 3, 30.5)
    bar.phase("verifying")
    task = bar.progress.tasks[0]
    assert task.description == "verifying" and task.completed == 3
    assert task.fields["gamma"] == "30.5"
    off = ProgressBar(False, 3)
    off.phase("verifying")
    assert off.progress is None


def test_synth_reports_its_phases_in_order(tmp_path, monkeypatch):
    """synth_file: progress after every iteration, then phase('verifying'), then (the bound
    being slower here) phase('optimality bound')."""
    import time

    import mrdesign.design.bound as bound_mod
    from mrdesign.api import synth_file

    real = bound_mod.bound_summary

    def slow(*args, **kwargs):
        time.sleep(3.0)
        return real(*args, **kwargs)

    monkeypatch.setattr(bound_mod, "bound_summary", slow)
    seen = []
    synth_file(SPECS / "paper.yaml", tmp_path / "p", iterations=2,
               progress=lambda i, n, g: seen.append(("progress", i, n)),
               phase=lambda text: seen.append(("phase", text)))
    assert seen == [("progress", 0, 2), ("progress", 1, 2), ("progress", 2, 2),
                    ("phase", "verifying"), ("phase", "optimality bound")]


def test_a_converged_run_is_reported_as_convergence(tmp_path):
    """A 2-state plant (its sensor every 3rd step, its actuator every 2nd) with -n 2000:
    Algorithm 1 converges (Problem 1 finds no decrease) long before; that is status
    converged, with no warning, and the requested count is the 2000 asked for."""
    import json

    spec = tmp_path / "c.yaml"
    spec.write_text("plant: {A: [[1.1, 0.2], [0, 0.9]], B: [[0], [1]], C: [[1, 0]]}\n"
                    "sensors: [{period: 3}]\nactuators: [{period: 2}]\n")
    r = run("synth", spec, "-n", "2000", "--out", tmp_path / "c", "--no-bound")
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["status"] == "converged" and doc["iterations_requested"] == 2000
    assert doc["iterations"] < 2000 and "has converged" in doc["stop_reason"]
    assert "warning" not in r.stderr and "of 2000 (converged" in r.stdout

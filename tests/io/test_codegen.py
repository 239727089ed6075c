"""`export --to c | python`: the controller as code, run step by step against `simulate`'s trace
(the C compiled with the machine's compiler; skipped where there is none)."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from mrdesign.api import simulate_file
from mrdesign.cli import app

from tests.support import SPECS

ENV = {"COLUMNS": "120", "NO_COLOR": "1"}
CC = shutil.which("cc") or shutil.which("gcc")
#: every spec of specs/: zero and hold input models, a pattern channel, M = 60, a continuous
#: plant, a family (its controller on the nominal plant)
CASES = sorted(p.stem for p in SPECS.glob("*.yaml"))


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(scope="module", params=CASES)
def design(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    r = run("synth", SPECS / f"{request.param}.yaml", "--out", d / "g", "-n", "1",
            "--no-bound", "-q")
    assert r.exit_code == 0, r.output
    _, spec, trace = simulate_file(d / "g.npz", steps=2 * spec_period(d / "g.npz") + 7, seed=4)
    return d, spec, trace


def spec_period(npz) -> int:
    with np.load(npz, allow_pickle=False) as z:
        return int(z["Ak"].shape[0])


def close(u_code: np.ndarray, u_trace: np.ndarray) -> None:
    scale = max(1.0, float(np.abs(u_trace).max()))
    assert np.abs(u_code - u_trace).max() <= 1e-12 * scale


def c_literal(v: float) -> str:
    return "NAN" if np.isnan(v) else repr(float(v))


@pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine")
def test_the_c_controller_gives_simulates_inputs_step_by_step(design, tmp_path):
    d, spec, trace = design
    r = run("export", d / "g.npz", "--to", "c", "-o", tmp_path / "ctl", "--json")
    assert r.exit_code == 0, r.output
    assert [f["file"] for f in json.loads(r.stdout)["files"]] == [str(tmp_path / "ctl.h"),
                                                                   str(tmp_path / "ctl.c")]
    steps, q, m = trace.y.shape[0], trace.y.shape[1], trace.u.shape[1]
    rows = ",\n".join("{" + ", ".join(c_literal(v) for v in row) + "}" for row in trace.y)
    (tmp_path / "main.c").write_text(f"""#include <math.h>
#include <stdio.h>
#include "ctl.h"
static const double Y[{steps}][{q}] = {{{rows}}};
int main(void)
{{
    ctl_state s;
    double u[CTL_N_INPUTS];
    int k, j;
    ctl_init(&s);
    for (k = 0; k < {steps}; k++) {{
        ctl_step(&s, Y[k], u);
        for (j = 0; j < CTL_N_INPUTS; j++)
            printf("%.17g%c", u[j], j + 1 < CTL_N_INPUTS ? ' ' : '\\n');
    }}
    return 0;
}}
""")
    build = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-o",
                            str(tmp_path / "ctl"), str(tmp_path / "ctl.c"),
                            str(tmp_path / "main.c")], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    out = subprocess.run([str(tmp_path / "ctl")], capture_output=True, text=True, check=True)
    u_c = np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])
    assert u_c.shape == (steps, m)
    close(u_c, trace.u)


def test_the_python_controller_gives_simulates_inputs_step_by_step(design, tmp_path):
    d, spec, trace = design
    r = run("export", d / "g.npz", "--to", "python", "-o", tmp_path / "ctl.py")
    assert r.exit_code == 0, r.output
    mod_spec = importlib.util.spec_from_file_location("ctl", tmp_path / "ctl.py")
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    c = mod.Controller()
    u_py = np.array([c.step(list(y)) for y in trace.y])
    close(u_py, trace.u)


def test_code_is_refused_for_a_controller_file_and_c_for_stdout(tmp_path):
    r = run("bound", SPECS / "paper.yaml", "--out", tmp_path / "b", "-q")
    assert r.exit_code == 0, r.output
    r = run("export", tmp_path / "b.npz", "--to", "c", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "observer-based" in r.output
    r = run("export", tmp_path / "b.npz", "--to", "c", "-o", "-")
    assert r.exit_code == 2 and "two files" in r.output


def test_the_python_control_example_of_the_usage_page_runs(tmp_path, monkeypatch):
    """The docs/usage.md block that closes the loop with the exported systems."""
    import re

    text = (SPECS.parent / "docs" / "usage.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S)
                 if "lateral.control.npz" in b)
    monkeypatch.chdir(tmp_path)
    r = run("synth", SPECS / "lateral.yaml", "--out", "out/lateral", "-n", "3", "--no-bound",
            "-q")
    assert r.exit_code == 0, r.output
    assert run("export", "out/lateral.npz", "--to", "control").exit_code == 0
    scope: dict = {}
    exec(compile(block, "docs/usage.md", "exec"), scope)
    with np.load("out/lateral.npz", allow_pickle=False) as z:
        gamma = float(z["gamma"])
    assert scope["gamma"] == pytest.approx(gamma, rel=1e-3)

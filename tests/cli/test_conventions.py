"""The command-line conventions of the README hold for every command: positional inputs, one
meaning per flag, --quiet everywhere, --json on stdout, help texts that name real files."""

from __future__ import annotations

import json
import re

import pytest
import typer
from typer.testing import CliRunner

from mrdesign.cli import app
from tests.support import ROOT, SPECS

runner = CliRunner()
ENV = {"COLUMNS": "200", "NO_COLOR": "1"}
GROUP = typer.main.get_command(app)
COMMANDS = sorted(GROUP.commands)
REPORTING = {"synth", "analyze", "bound", "batch", "simulate", "export", "rates"}
POSITIONAL = {"synth": "SPEC", "bound": "SPEC", "analyze": "DESIGN", "simulate": "DESIGN",
              "export": "DESIGN", "batch": "FOLDER", "new": "PATH", "rates": "SPEC"}


def _options(name):
    return {opt: p for p in GROUP.commands[name].params if p.param_type_name == "option"
            for opt in p.opts}


def test_every_command_is_walked():
    assert set(COMMANDS) == {"synth", "analyze", "batch", "bound", "simulate", "schema", "new",
                             "export", "rates"}


@pytest.mark.parametrize("name", COMMANDS)
def test_help_usage_and_files_named(name):
    r = runner.invoke(app, [name, "--help"], env=ENV)
    assert r.exit_code == 0
    usage = next(line for line in r.stdout.splitlines() if "Usage:" in line)
    assert "{" not in usage                                 # SPEC, DESIGN, not {spec}
    if name in POSITIONAL:
        assert POSITIONAL[name] in usage
    for ref in re.findall(r"\b((?:docs|specs|schema|bench)/[\w./-]+\.(?:md|yaml|json))", r.stdout):
        assert (ROOT / ref).exists(), f"{name} --help names {ref}, which does not exist"


@pytest.mark.parametrize("name", COMMANDS)
def test_shared_flags_mean_one_thing(name):
    opts = _options(name)
    quiet = opts["--quiet"]
    assert "-q" in quiet.opts and quiet.is_flag
    assert quiet.help == _options("synth")["--quiet"].help
    if name in REPORTING:
        assert opts["--json"].is_flag and opts["--json"].help == _options("synth")["--json"].help
    else:
        assert "--json" not in opts
    meaning = {"-n": "--iterations", "-q": "--quiet", "-o": "--out", "-g": "--gains",
               "-j": "--jobs", "-w": "--workers", "-t": "--to"}
    for short, long in meaning.items():
        if short in opts:
            assert long in opts[short].opts, f"{name}: {short} is not {long}"
    if POSITIONAL.get(name) == "DESIGN":
        assert "--gains" in opts


@pytest.fixture(scope="module")
def paper_npz(tmp_path_factory):
    out = tmp_path_factory.mktemp("conv") / "p"
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "2", "-q", "--no-bound",
                            "-o", str(out)], env=ENV)
    assert r.exit_code == 0, r.stderr
    return out.with_suffix(".npz")


@pytest.mark.parametrize("name", ["analyze", "simulate", "export"])
def test_design_is_positional_and_gains_its_alias(name, paper_npz, tmp_path):
    extra = {"analyze": ["--json"], "simulate": ["--steps", "20", "--json", "-o",
                                                 str(tmp_path / "t")],
             "export": ["--to", "json", "-o", str(tmp_path / "g.json")]}[name]
    a = runner.invoke(app, [name, str(paper_npz), *extra], env=ENV)
    b = runner.invoke(app, [name, "--gains", str(paper_npz), *extra], env=ENV)
    assert a.exit_code == 0 and b.exit_code == 0, a.stderr + b.stderr
    assert a.stdout == b.stdout
    none = runner.invoke(app, [name, *extra], env=ENV)
    assert none.exit_code == 2 and "DESIGN" in none.stderr
    both = runner.invoke(app, [name, str(paper_npz), "--gains", str(tmp_path / "x.npz"),
                               *extra], env=ENV)
    assert both.exit_code == 2 and "not both" in both.stderr


def test_out_dash_is_stdout_where_one_file_is_written(paper_npz, tmp_path):
    a = runner.invoke(app, ["analyze", str(paper_npz), "-o", "-"], env=ENV)
    assert a.exit_code == 0 and json.loads(a.stdout)["ok"]
    e = runner.invoke(app, ["export", str(paper_npz), "--to", "json", "-o", "-"], env=ENV)
    assert e.exit_code == 0 and json.loads(e.stdout)["F"]
    s = runner.invoke(app, ["schema", "-o", "-"], env=ENV)
    assert s.exit_code == 0 and json.loads(s.stdout)["type"] == "object"
    assert not (tmp_path / "-").exists() and not (ROOT / "-").exists()


@pytest.mark.parametrize("args", [["synth", "{spec}", "-n", "1"], ["bound", "{spec}"],
                                  ["simulate", "{npz}", "--steps", "10"], ["rates", "{spec}"]])
def test_out_dash_is_refused_where_files_are_written(args, paper_npz, tmp_path, monkeypatch):
    """A PREFIX names several files: '-' is refused with one line naming --out, before any
    work, and nothing is written."""
    monkeypatch.chdir(tmp_path)
    argv = [a.format(spec=SPECS / "paper.yaml", npz=paper_npz) for a in args]
    r = runner.invoke(app, [*argv, "-o", "-"], env=ENV)
    assert r.exit_code == 2 and "--out -" in r.stderr and len(r.stderr.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("folder", ["made/", "existing"])
def test_a_prefix_that_is_a_folder_takes_the_default_name(folder, tmp_path, paper_npz):
    """synth -o DIR/ (made when missing) or an existing DIR writes DIR/<spec stem>.npz, not
    ./DIR.npz; simulate likewise writes DIR/<design stem>-trace.npz."""
    (tmp_path / "existing").mkdir()
    target = tmp_path / folder
    r = runner.invoke(app, ["synth", str(SPECS / "paper.yaml"), "-n", "1", "--no-bound", "-q",
                            "-o", str(target) + ("/" if folder.endswith("/") else "")], env=ENV)
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in target.iterdir()) == ["paper.json", "paper.npz"]
    assert not (tmp_path / "made.npz").exists() and not (tmp_path / "existing.npz").exists()
    r = runner.invoke(app, ["simulate", str(paper_npz), "--steps", "10", "-q", "-o",
                            str(tmp_path / "existing")], env=ENV)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "existing" / f"{paper_npz.stem}-trace.npz").exists()


@pytest.mark.parametrize("args", [["synth", "{spec}"], ["bound", "{spec}", "-o", "{bad}"],
                                  ["rates", "{spec}", "-o", "{bad}"],
                                  ["simulate", "{npz}", "-o", "{bad}"],
                                  ["analyze", "{npz}", "-o", "{bad}.json"],
                                  ["export", "{npz}", "--to", "json", "-o", "{bad}.json"],
                                  ["new", "{bad}.yaml"], ["schema", "-o", "{bad}.json"]])
@pytest.mark.parametrize("bad", ["/proc/mrdesign-test/out", "{tmp}/file.txt/out"])
def test_an_unwritable_output_is_one_line_and_exit_2_before_any_work(args, bad, paper_npz,
                                                                     tmp_path, monkeypatch):
    """A place no file can be created in (under /proc, or below a file) is refused in one
    line naming it, exit 2; synth and bound refuse it before designing."""
    import mrdesign.design.algorithm
    import mrdesign.design.bound

    (tmp_path / "file.txt").write_text("x")
    bad = bad.format(tmp=tmp_path)

    def never(*a, **k):
        raise AssertionError("the design ran before the output was checked")
    monkeypatch.setattr(mrdesign.design.algorithm, "synthesize", never)
    monkeypatch.setattr(mrdesign.design.bound, "bound_summary", never)
    argv = [a.format(spec=SPECS / "paper.yaml", npz=paper_npz, bad=bad) for a in args]
    if argv[0] == "synth":
        argv += ["-o", bad]
    r = runner.invoke(app, argv, env=ENV)
    assert r.exit_code == 2, r.output
    assert "cannot write" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "internal error" not in r.stderr and "Traceback" not in r.output


@pytest.mark.parametrize("args", [["analyze", "{npz}"], ["simulate", "{npz}", "--steps", "20",
                                                          "-o", "{tmp}/t"],
                                  ["export", "{npz}", "--to", "mat", "-o", "{tmp}/g.mat"],
                                  ["new", "{tmp}/n.yaml"], ["schema", "-o", "{tmp}/s.json"]])
def test_quiet_prints_nothing_on_success(args, paper_npz, tmp_path):
    argv = [a.format(npz=paper_npz, tmp=tmp_path) for a in args] + ["-q"]
    r = runner.invoke(app, argv, env=ENV)
    assert r.exit_code == 0, r.stderr
    assert r.stdout == "" and r.stderr == ""


BAD_INPUTS = [
    ["synth", "{tmp}/missing.yaml"], ["synth", "{npz}"], ["synth", "{tmp}"],
    ["bound", "{tmp}/missing.yaml"], ["bound", "{npz}"],
    ["analyze", "{tmp}/missing.npz"], ["analyze", "{spec}"], ["analyze", "{tmp}"],
    ["analyze", "{npz}", "--spec", "{npz}"], ["analyze", "{npz}", "--rtol", "-1"],
    ["simulate", "{spec}"], ["simulate", "{tmp}/missing.npz"], ["simulate", "{npz}",
                                                                   "--steps", "0"],
    ["export", "{npz}", "--to", "xls"], ["export", "{spec}", "--to", "mat"], ["export", "{npz}"],
    ["batch", "{tmp}/nowhere"], ["batch", "{spec}"], ["batch", "{tmp}", "--jobs", "0"],
    ["new", "{spec}"], ["new", "{tmp}/x.yaml", "--states", "0"],
    ["new", "{tmp}/x.yaml", "--from-mat", "{spec}"],
    ["rates", "{tmp}/missing.yaml"], ["rates", "{npz}"], ["rates", "{spec}"],
    ["rates", "{spec}", "--executor", "ray"], ["rates", "{spec}", "--scheduler", "tcp://x:1"],
]


@pytest.mark.parametrize("args", BAD_INPUTS, ids=[" ".join(a) for a in BAD_INPUTS])
def test_bad_input_is_exit_2_without_internal_error(args, paper_npz, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text((SPECS / "paper.yaml").read_text())
    argv = [a.format(npz=paper_npz, tmp=tmp_path, spec=spec) for a in args]
    before = sorted(p.name for p in tmp_path.iterdir())
    r = runner.invoke(app, argv, env=ENV)
    assert r.exit_code == 2, (r.exit_code, r.output)
    assert "internal error" not in r.output and "Traceback" not in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before       # nothing written


def test_the_wrong_kind_of_file_is_named_with_the_command_that_reads_it(paper_npz, tmp_path):
    """A spec given to analyze, a result given to synth, a trace or a JSON summary given to
    analyze: one line saying what the file is and what to run, exit 2."""
    r = runner.invoke(app, ["simulate", str(paper_npz), "--steps", "10", "-q", "-o",
                            str(tmp_path / "t")], env=ENV)
    assert r.exit_code == 0, r.output
    summary = paper_npz.with_suffix(".json")
    assert summary.exists()
    cases = [(["analyze", str(SPECS / "paper.yaml")], "this is a spec"),
             (["synth", str(paper_npz)], "a result file, not a spec"),
             (["synth", str(summary)], "a result file, not a spec"),
             (["analyze", str(tmp_path / "t.npz")], "a simulation trace"),
             (["analyze", str(summary)], "JSON summary")]
    for argv, words in cases:
        r = runner.invoke(app, argv, env=ENV)
        assert r.exit_code == 2 and words in r.stderr, (argv, r.output)
        assert len(r.stderr.strip().splitlines()) == 1, (argv, r.stderr)


@pytest.mark.parametrize("args", [["synth", "{missing}", "--json"],
                                  ["bound", "{missing}", "--json"],
                                  ["analyze", "{missing}", "--json"],
                                  ["simulate", "{missing}", "--json"],
                                  ["batch", "{tmp}", "--json"]])
def test_json_on_a_failure_is_a_json_error_document(args, tmp_path):
    """--json means a script reads stdout: a failure prints {"ok": false, "error": ...} with
    the error's type, exit code and messages there, beside the usual line on stderr."""
    argv = [a.format(missing=tmp_path / "missing.yaml", tmp=tmp_path) for a in args]
    r = runner.invoke(app, argv, env=ENV)
    assert r.exit_code == 2, r.output
    doc = json.loads(r.stdout)
    assert doc["ok"] is False and doc["error"]["exit_code"] == 2
    assert doc["error"]["messages"] and doc["error"]["messages"][0] in r.stderr


USAGE_ERRORS = [(["export"], "missing DESIGN"),
                (["analyze"], "missing DESIGN"),
                (["export", "{npz}"], "missing --to"),
                (["synth"], "Missing argument 'SPEC'"),
                (["synth", "{spec}", "--bogus"], "No such option: --bogus"),
                (["synth", "{spec}", "--iterations", "abc"], "'abc' is not a valid"),
                (["nosuch"], "No such command 'nosuch'")]


@pytest.mark.parametrize("args,words", USAGE_ERRORS, ids=[" ".join(a) for a, _ in USAGE_ERRORS])
def test_a_usage_error_is_one_line_naming_the_help(args, words, paper_npz):
    """A missing argument, an unknown option or a bad value: one `error:` line on stderr that
    points to the command's --help, exit 2, no box."""
    argv = [a.format(npz=paper_npz, spec=SPECS / "paper.yaml") for a in args]
    r = runner.invoke(app, argv, env=ENV)
    assert r.exit_code == 2, (r.exit_code, r.output)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], r.stderr
    assert "--help" in lines[0] and "╭" not in r.output and r.stdout == ""

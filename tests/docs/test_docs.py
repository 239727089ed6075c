"""The docs describe the code as it is: generated parts are current, the README's example output
is what the command prints, links resolve, and no tracked file points outside the repository or
keeps a development diary."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from mrdesign.cli import app
from tests.support import ROOT, SPECS


def test_generated_docs_are_current():
    """docs/spec.md's field tables, docs/settings.md and the README's bench table are what
    docs/generate.py makes from the code and bench/results/."""
    p = subprocess.run([sys.executable, str(ROOT / "docs" / "generate.py"), "--check"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def _rows(block: str) -> dict[str, list[str]]:
    """Table rows of a rich summary: label -> the row's text (continuation lines joined)."""
    rows, last = {}, None
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip("│").split("│")] if line.startswith("│") else []
        if len(cells) != 2:
            continue
        label, value = cells
        if label:
            last = label
            rows[label] = [value]
        elif last is not None:
            rows[last].append(value)
    return {k: " ".join(v) for k, v in rows.items()}


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]\d+)?|\d+(?=\s|$|\))", text)]


#: rows (and plain-output numbers) that depend on where on a flat optimum Algorithm 1 ended:
#: other CPUs' rounding (OpenBLAS and numpy pick other kernels) moves them by percents while
#: γ moves in the fifth digit, so they are compared within a factor of 2, sign included
_PATH_ROWS = ("ρ(Φ) per period, F / L / loop", "LMI certificate", "starts")
#: where a start stops on a flat optimum (which iteration, by which rule) moves with the same
#: rounding: the "stopped" row's words and the iterations done are not compared (the γ are)
_STOP_ROWS = ("stopped",)
_ITERATIONS_ROW = "iterations"
_PATH_PLAIN = re.compile(r"Gsim = \S+ = (-?\d+\.\d+)")


def _agree(x: float, y: float, loose: bool) -> bool:
    if abs(x) < 1e-4:               # a residual or relative difference: solver noise, tiny too
        return abs(y) < 1e-4 and x * y >= 0
    if loose:
        return x == y or (x * y > 0 and 0.5 <= y / x <= 2.0)
    return y == pytest.approx(x, rel=1e-3, abs=1e-9)


def test_the_readme_examples_are_what_the_commands_print(tmp_path, monkeypatch):
    """Every <!-- example: ... --> block of the README, run in order in one folder: a table
    has the same rows and each row the same numbers to 1e-3 (other CPUs' rounding moves γ in
    the fifth digit), the time, the stop rule and the iterations done excepted (_STOP_ROWS),
    the rows of _PATH_ROWS within a factor of 2 and
    residuals (below 1e-4) small with the same sign; plain output has the same numbers in
    order, a simulation's Gsim within a factor of 2."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"<!-- example: mrdesign ([^>]*) -->\n```\n\$ [^\n]*\n(.*?)```",
                        text, re.S)
    assert len(blocks) >= 4, "README.md lost its <!-- example: ... --> blocks"
    (tmp_path / "specs").symlink_to(SPECS)
    monkeypatch.chdir(tmp_path)
    for command, block in blocks:
        r = CliRunner().invoke(app, command.split(), env={"COLUMNS": "80", "NO_COLOR": "1"})
        assert r.exit_code == 0, (command, r.output)
        want, got = _rows(block), _rows(r.stdout)
        plain = not want
        if plain:                                     # plain output: all its numbers
            want, got = {"": " ".join(block.split())}, {"": " ".join(r.stdout.split())}
        assert list(want) == list(got), command
        for label in want:
            if label == "time" or label in _STOP_ROWS:
                continue
            a, b = _numbers(want[label]), _numbers(got[label])
            if label == _ITERATIONS_ROW and not plain:        # "K of N (...)": not K
                a, b = a[1:], b[1:]
            assert len(a) == len(b), (command, label)
            loose = {float(x) for x in _PATH_PLAIN.findall(want[label])} if plain else set()
            for x, y in zip(a, b):
                assert _agree(x, y, label in _PATH_ROWS or x in loose), (command, label,
                                                                           want[label])


def _block(text: str, command: str) -> dict[str, list[float]]:
    """The numbers of each row of the README's example block of ``command``."""
    block = re.search(r"<!-- example: mrdesign " + re.escape(command) + r" -->\n```\n.*?```",
                      text, re.S).group(0)
    return {k: _numbers(v) for k, v in _rows(block).items()}


def test_the_readme_prose_figures_are_those_of_its_examples():
    """The figures the README's prose quotes are the ones its example blocks show (which the
    test above checks against the commands): the paper's certified γ and its gap to γ*, and
    where the lateral design's two starts end against γ*."""
    text = (ROOT / "README.md").read_text()
    paper = _block(text, "synth specs/paper.yaml --out out/paper --check")
    m = re.search(r"γ\s+=\s+([\d.]+)\s+is\s+below\s+the\s+paper's\s+31\.8283\s+and\s+([\d.]+)\s+%\s+above\s+γ\*", text)
    assert m, "README.md lost the sentence on the paper's γ"
    assert float(m.group(1)) == paper["γ (certified, Theorem 5.1)"][0]
    gap = paper["optimality bound γ*"][1]                   # γ/γ*
    assert float(m.group(2)) == pytest.approx(100 * (gap - 1), abs=5e-4)
    lateral = _block(text, "synth specs/lateral.yaml --out out/lateral --check")
    gamma_star = lateral["optimality bound γ*"][0]
    start0, start1 = lateral["starts"][-2:]
    m = re.search(r"ends\s+within\s+([\de.-]+)\s+of\s+it;\s+start\s+0,\s+from\s+Theorems\s+5\.2\s+"
                  r"and\s+5\.3,\s+ends\s+([\d.]+)\s+%\s+above\s+it", text)
    assert m, "README.md lost the sentence on the lateral design's starts"
    assert start1 / gamma_star - 1 <= float(m.group(1))
    assert float(m.group(2)) == pytest.approx(100 * (start0 / gamma_star - 1), abs=0.05)


_LINE_SEARCH = re.compile(r"On the paper's example γ after 60 iterations\s+is ([\d.]+) with it "
                          r"and ([\d.]+) without")


def _line_search_figures() -> tuple[float, float]:
    m = _LINE_SEARCH.search((ROOT / "docs" / "method.md").read_text())
    assert m, "docs/method.md lost the sentence on the line search's effect"
    return float(m.group(1)), float(m.group(2))


def test_the_method_page_quotes_the_paper_run(paper_result):
    """docs/method.md's γ after 60 iterations of the paper's example (with the line search,
    the default) is the design's to 1e-4 relative: other CPUs' rounding (OpenBLAS's kernel
    families) moves γ in the fifth significant digit."""
    with_it, without = _line_search_figures()
    assert paper_result.gamma_history[-1] == pytest.approx(with_it, rel=1e-4)
    assert with_it < without


def test_the_method_page_quotes_the_run_without_line_search(paper_spec):
    """... and its γ without the line search (``extrapolation_steps = 0``) is that run's."""
    from mrdesign.api import synthesize
    from mrdesign.settings import DEFAULTS

    _, without = _line_search_figures()
    r = synthesize(paper_spec, settings=DEFAULTS.replace(algorithm={"extrapolation_steps": 0}))
    assert r.gamma_history[-1] == pytest.approx(without, rel=1e-4)


_SETTING = r"`Settings\.(\w+)\.(\w+)`"
_NUM = r"\d+(?:\.\d+)?(?:e-?\d+)?"
#: "1e-9 (`Settings.g.f`)", "4 doublings, `Settings.g.f`" inside one parenthesis after the number,
#: and "`Settings.g.f` (1e-8, 1e-6)": the number quoted for a setting
_AFTER = re.compile(r"(?<![\d.])(" + _NUM + r")[^()\n\d,]{0,12}\([^()]*?" + _SETTING)
_BEFORE = re.compile(_SETTING + r"`?:? \(((?:" + _NUM + r"s?(?:, )?)+)\)")


def _default_numbers(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in _default_numbers(v)]
    if isinstance(value, (tuple, list)):
        return [x for v in value for x in _default_numbers(v)]
    if isinstance(value, bool):
        return []
    if isinstance(value, str):
        return [float(x) for x in re.findall(_NUM, value)]
    return [float(value)] if isinstance(value, (int, float)) else []


def test_the_settings_the_docs_name_exist_with_the_values_they_quote():
    """Every `Settings.group.field` the docs name is a field, and a number quoted for it
    ("1e-9 (`Settings.lmi.margin_rel`)", "`Settings.bound.margins` (1e-8, 1e-6)") is its
    default."""
    from mrdesign.settings import DEFAULTS

    pages = [ROOT / "README.md", ROOT / "bench" / "README.md",
             *(p for p in (ROOT / "docs").glob("*.md") if p.name != "settings.md")]
    quoted = 0
    for page in pages:
        text = page.read_text()
        for group, name in re.findall(_SETTING, text):
            assert hasattr(getattr(DEFAULTS, group, None), name), f"{page.name}: {group}.{name}"
        for num, group, name in _AFTER.findall(text):
            default = _default_numbers(getattr(getattr(DEFAULTS, group), name))
            assert float(num) in default, f"{page.name}: {num} for {group}.{name} ({default})"
            quoted += 1
        for group, name, nums in _BEFORE.findall(text):
            default = _default_numbers(getattr(getattr(DEFAULTS, group), name))
            assert [float(x) for x in re.findall(_NUM, nums)] == default, f"{page.name}: {group}.{name}"
            quoted += 1
    assert quoted >= 8, "the docs no longer quote setting values this test can read"


def test_links_in_the_docs_resolve():
    for page in [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), ROOT / "bench" / "README.md"]:
        for target in re.findall(r"\]\(([\w./-]+\.(?:md|png|yaml|json|py))\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page.name}: {target}"


def _tracked() -> list:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT)
    return [ROOT / f for f in out.stdout.split()]


def test_no_file_points_outside_the_repository_or_keeps_a_diary():
    """A clone has only its own files; history belongs in git and CHANGELOG.md, not in the code or
    the docs (pytest's fixture scope is no diary)."""
    # assembled, so that this file does not contain the words it looks for
    outside, diary, scope = "../" + "shared", r"\bsess" + r"ions?\b", 'scope="sess' + 'ion"'
    bad = []
    for path in _tracked():
        if path.name == "CHANGELOG.md" or path.suffix in (".npz", ".png") or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if outside in line or re.search(diary, line.replace(scope, ""), re.I):
                bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    assert bad == []


def test_readme_stays_short():
    """README.md is for users and stays within 300 lines; the depth is in docs/."""
    assert len((ROOT / "README.md").read_text().splitlines()) <= 300

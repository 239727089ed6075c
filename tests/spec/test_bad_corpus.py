"""The bad-spec corpus (tests/data/bad): every file is refused by `mrdesign synth` with exit 2,
one line per problem carrying the words its `# error:` header lines name, no traceback and
nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from mrdesign.cli import app
from tests.support import DATA

BAD = DATA / "bad"
CASES = sorted(BAD.glob("*.yaml"))


def expected(path: Path) -> list[str]:
    lines = path.read_bytes().decode("utf-8", errors="replace").splitlines()
    return [ln[len("# error:"):].strip() for ln in lines if ln.startswith("# error:")]


def test_corpus_is_large_enough():
    assert len(CASES) >= 30
    assert all(expected(p) for p in CASES), [p.name for p in CASES if not expected(p)]


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_bad_spec_refused(path, tmp_path):
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["synth", str(path), "--out", str(out / "x")],
                           env={"COLUMNS": "200", "NO_COLOR": "1"})
    assert r.exit_code == 2, (r.exit_code, r.output)
    err = r.stderr
    assert "Traceback" not in r.output and "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("error: ") for ln in lines), err
    for words in expected(path):
        assert any(words in ln for ln in lines), (words, err)
    assert not out.exists() or not any(out.iterdir())

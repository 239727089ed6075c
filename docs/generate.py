"""Regenerate the parts of the docs that are made from the code and from data:

* docs/spec.md, between ``<!-- generated: spec-fields -->`` and ``<!-- end: spec-fields -->``:
  the spec's fields, from the tables of mrdesign/spec/model.py (the loader and the JSON Schema
  read the same tables);
* docs/settings.md: every field of mrdesign.settings.Settings with its default and doc line;
* README.md, between ``<!-- generated: bench -->`` and ``<!-- end: bench -->``: the latest
  benchmark table, from bench/results/*.json (the newest file); bench/README.md, between the
  ``corpus`` markers: the latest real-plant corpus table (bench/results/corpus-*.json), and
  between the ``convergence`` markers the latest bench/convergence.py table.

    python docs/generate.py            # rewrite them
    python docs/generate.py --check    # exit 1 if any is out of date (a test runs this)
    python docs/generate.py --examples # also rerun the README's example commands
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _row(*cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def _range(o) -> str:
    parts = []
    if o.minimum is not None:
        parts.append(f">= {o.minimum:g}")
    if o.exclusive_minimum is not None:
        parts.append(f"> {o.exclusive_minimum:g}")
    if o.maximum is not None:
        parts.append(f"<= {o.maximum:g}")
    if o.exclusive_maximum is not None:
        parts.append(f"< {o.exclusive_maximum:g}")
    if o.choices:
        parts.append(" \\| ".join(o.choices))
    if o.auto:
        parts.append("or auto")
    return ", ".join(parts)


def spec_fields() -> str:
    from mrdesign.spec import model as S

    out = []
    for title, table in (("top level", S.TOP_FIELDS), ("plant", S.PLANT_FIELDS),
                         ("sensors[i], actuators[j]", S.CHANNEL_FIELDS),
                         ("evaluation (matrices)", S.EVALUATION_FIELDS)):
        out += [f"#### {title}", "", "| key | meaning |", "|---|---|"]
        out += [_row(f"`{k}`", v) for k, v in table.items()]
        out.append("")
    defaults = {"design": S.DesignOptions(), "simulation": S.SimulationOptions()}
    for title, table in (("design", S.DESIGN_OPTIONS), ("simulation", S.SIMULATION_OPTIONS),
                         ("expect", S.EXPECT_OPTIONS)):
        out += [f"#### {title}", "", "| key | type | range | default | meaning |",
                "|---|---|---|---|---|"]
        for k, o in table.items():
            d = getattr(defaults.get(title), k, None) if title in defaults else None
            shown = "—" if d is None else f"`{d}`"
            out.append(_row(f"`{k}`", o.kind, _range(o) or "—", shown, o.description))
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def settings_page() -> str:
    from mrdesign.settings import Settings

    lines = ["# Settings", "",
             "Every tolerance and heuristic of mrdesign is a field of "
             "`mrdesign.settings.Settings`,",
             "a frozen dataclass of groups, one per stage; `mrdesign.settings.DEFAULTS` is "
             "what every",
             "function uses unless given another, made with `Settings.replace` "
             "(`synthesize(spec,",
             'settings=DEFAULTS.replace(verify={"budget_s": 30.0}))`). This page is generated '
             "from the",
             "class (`python docs/generate.py`)."]
    table = Settings.table()
    for group, gdoc in Settings.groups():
        lines += ["", f"## `{group}`: {gdoc}", "", "| field | default | meaning |",
                  "|---|---|---|"]
        for name, default, doc in table:
            if name.partition(".")[0] != group:
                continue
            value = dict(default) if isinstance(default, dict) else default
            if isinstance(value, dict) and value and all(isinstance(v, tuple) for v in
                                                          value.values()):
                value = {k: [dict(o) for o in v] for k, v in value.items()}
            elif isinstance(value, tuple) and value and isinstance(value[0], dict):
                value = [dict(o) for o in value]
            lines.append(_row(f"`{name}`", f"`{value!r}`", doc))
    return "\n".join(lines) + "\n"


def _cell(v, fmt: str) -> str:
    """A table cell: v formatted, or a dash when it is missing (None or NaN)."""
    return "—" if v is None or v != v else format(v, fmt)


def _newest(files) -> tuple[dict, Path] | None:
    """The results document with the latest date among ``files`` (and its path), or None."""
    docs = [(json.loads(f.read_text()), f) for f in sorted(files)]
    return max(docs, key=lambda d: d[0].get("date", "")) if docs else None


def _heading(script: str, doc: dict, path: Path, extra: str = "") -> str:
    return (f"`{script}` on {doc['machine']['cpu']} ({doc['date']}, "
            f"{doc['machine']['cores']} cores{extra}; `{path.relative_to(ROOT)}`):")


def bench_table() -> str | None:
    """The newest results file as a Markdown table, or None when there is none."""
    newest = _newest(f for f in (ROOT / "bench" / "results").glob("*.json")
                     if not f.name.startswith(("corpus-", "convergence-", "families-", "rates-")))
    if newest is None:
        return None
    doc, path = newest
    lines = [_heading("make bench", doc, path), "",
             "| case | M | n | N_d | iterations | wall s | s/iter | γ | RSS MiB |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        def f(key, fmt):
            return _cell(r.get(key), fmt)
        lines.append(_row(r["case"], f("M", "d"), f("n", "d"), f("N_d", "d"),
                          f("iterations", "d"), f("wall_s", ".2f"),
                          f("s_per_iteration", ".3f"), f("gamma", ".4f"),
                          f("peak_rss_mib", ".0f")))
    return "\n".join(lines) + "\n"


def corpus_table() -> str | None:
    """The newest corpus results (bench/run.py --corpus) as a Markdown table, or None."""
    newest = _newest(f for f in (ROOT / "bench" / "results").glob("corpus-*.json")
                     if not f.name.startswith("corpus-starts"))
    if newest is None:
        return None
    doc, path = newest
    its = doc.get("iterations") or "the specs' 60"
    lines = [_heading("bench/run.py --corpus", doc, path, f", {its} iterations"), "",
             "| plant | n | m | q | M | iterations | wall s | γ | γ* | γ/γ* | status | verified |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        if r.get("status") in ("timeout", "failed"):
            lines.append(_row(r["case"], *["—"] * 5, f"{r['wall_s']:.0f}", "—", "—", "—",
                              r["status"], "—"))
            continue
        def f(key, fmt):
            return _cell(r.get(key), fmt)
        lines.append(_row(r["case"], r["n"], r["m"], r["q"], r["M"], r["iterations"],
                          f("wall_s", ".1f"), f("gamma", ".5g"), f("gamma_bound", ".5g"),
                          f("gap", ".4f"), r["status"], "yes" if r["verified"] else "**no**"))
    return "\n".join(lines) + "\n"


def corpus_starts_table() -> str | None:
    """The newest multi-start corpus run (bench/run.py --corpus --corpus-starts K) beside
    the one-start corpus run of the same machine, with the median and worst gaps and the
    median time ratio; None when either is missing."""
    results = ROOT / "bench" / "results"
    newest = _newest(results.glob("corpus-starts*.json"))
    if newest is None:
        return None
    doc, path = newest
    one = results / f"corpus-{path.name.split('-', 2)[2]}"
    if not one.exists():
        return None
    base = {r["case"]: r for r in json.loads(one.read_text())["rows"]}
    k = doc["starts"]
    lines = [_heading(f"bench/run.py --corpus --corpus-starts {k}", doc, path,
                      f"; 1 start: `{one.relative_to(ROOT)}`"), "",
             f"| plant | n | γ* | 1 start: γ/γ* | s | {k} starts: γ/γ* | s | status | verified |",
             "|---|---|---|---|---|---|---|---|---|"]
    gaps1, gaps, ratios = [], [], []
    for r in doc["rows"]:
        b = base.get(r["case"], {})
        if r.get("gap") is not None and b.get("gap") is not None:
            gaps1.append(b["gap"])
            gaps.append(r["gap"])
        if r.get("status") not in ("timeout", "failed") and b.get("wall_s"):
            ratios.append(r["wall_s"] / b["wall_s"])
        lines.append(_row(r["case"], _cell(r.get("n"), "d"), _cell(r.get("gamma_bound"), ".5g"),
                          _cell(b.get("gap"), ".4f"), _cell(b.get("wall_s"), ".1f"),
                          _cell(r.get("gap"), ".4f"), _cell(r.get("wall_s"), ".1f"),
                          r.get("status", "—"),
                          "yes" if r.get("verified") else "**no**"))
    if gaps:
        lines += ["", f"- median gap: 1 start {statistics.median(gaps1):.4f}, {k} starts "
                      f"{statistics.median(gaps):.4f}; worst: {max(gaps1):.4f}, {max(gaps):.4f} "
                      f"({len(gaps)} plants with γ*)",
                  f"- time of {k} starts / 1 start, median: {statistics.median(ratios):.2f}"]
    return "\n".join(lines) + "\n"


def convergence_table() -> str | None:
    """The newest convergence results (bench/convergence.py) as a Markdown table with its
    summary, or None."""
    newest = _newest((ROOT / "bench" / "results").glob("convergence-*.json"))
    if newest is None:
        return None
    doc, path = newest
    lines = [_heading("bench/convergence.py", doc, path), "",
             "| problem | γ after 10 | 30 | 60 | γ* | γ/γ* | s | 2 starts: γ | γ/γ* | s |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    f = _cell
    for r in doc["rows"]:
        one, two, g = r["starts1"], r["starts2"], r["gamma_at"]
        lines.append(_row(r["problem"], f(g["10"], ".5g"), f(g["30"], ".5g"),
                          f(g["60"], ".5g"), f(r["gamma_bound"], ".5g"), f(one["gap"], ".4f"),
                          f(one["time_s"], ".1f"), f(two["gamma"], ".5g"),
                          f(two["gap"], ".4f"), f(two["time_s"], ".1f")))
    lines += ["", *(f"- {k}: {v:.4f}" for k, v in doc["summary"].items())]
    return "\n".join(lines) + "\n"


def _results_table(kind: str, script: str, columns: list[str], cells) -> str | None:
    """The newest bench/results/KIND-*.json as a Markdown table (``cells(row, f)`` gives a
    row's cells, ``f(key, fmt)`` one number), or None when there is none."""
    newest = _newest((ROOT / "bench" / "results").glob(f"{kind}-*.json"))
    if newest is None:
        return None
    doc, path = newest
    lines = [_heading(script, doc, path), "", "| " + " | ".join(columns) + " |",
             "|" + "---|" * len(columns)]
    for r in doc["rows"]:
        lines.append(_row(*cells(r, lambda key, fmt, r=r: _cell(r.get(key), fmt))))
    return "\n".join(lines) + "\n"


def families_table() -> str | None:
    """The newest family results (bench/families.py) as a Markdown table, or None."""
    def cells(r, f):
        return (r["case"], r["models"], r["n"], r["M"], r["iterations"], f("wall_s", ".1f"),
                f"{f('gamma', '.5g')} ({r['worst_model']})",
                "yes" if r["verified"] else "**no**",
                f"{f('nominal_wall_s', '.1f')}, {f('nominal_gamma', '.5g')}, "
                f"{f('nominal_worst', '.5g')} ({r['nominal_worst_model']})",
                f("family_bound", ".5g"), f("price", ".4f"), f("time_ratio", ".2f"))
    return _results_table("families", "bench/families.py", [
        "family", "models", "n", "M", "iterations", "wall s", "worst γ (model)", "verified",
        "nominal design: wall s, γ, worst γ on the family (model)", "max γ*",
        "worst γ / max γ*", "time / nominal"], cells)


def rates_table() -> str | None:
    """The newest rate-study results (bench/rates.py) as a Markdown table, or None."""
    def cells(r, f):
        designs = ", ".join(f"{d['gap']:.6f}" + (" (yes)" if d["verified"] else " (**no**)")
                            for d in r["designs"]) or "—"
        return (r["case"], r["n"], r["schedules"], r["max_M"], r["with_bound"], r["front"],
                f("wall_s", ".1f"), f("max_rel_diff_to_bound", ".1e"), designs,
                f("dask_wall_s", ".1f"), f("dask_max_rel_diff", ".1e"))
    return _results_table("rates", "bench/rates.py", [
        "case", "n", "schedules", "max M", "with γ*", "on the front", "wall s",
        "max rel. diff. to `bound`", "designs: γ/γ* (verified)", "Dask wall s",
        "Dask max rel. diff."], cells)


def _replace_block(text: str, name: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- generated: {name}[^>]*-->\n)(.*?)(<!-- end: {name} -->)",
                         re.S)
    if not pattern.search(text):
        raise SystemExit(f"no '{name}' block")
    return pattern.sub(lambda m: m.group(1) + body + m.group(3), text)


def outputs() -> dict[Path, str]:
    spec = ROOT / "docs" / "spec.md"
    out = {spec: _replace_block(spec.read_text(), "spec-fields", spec_fields()),
           ROOT / "docs" / "settings.md": settings_page()}
    for path, name, table in ((ROOT / "README.md", "bench", bench_table()),
                              (ROOT / "bench" / "README.md", "corpus", corpus_table()),
                              (ROOT / "bench" / "README.md", "corpus-starts",
                               corpus_starts_table()),
                              (ROOT / "bench" / "README.md", "convergence",
                               convergence_table()),
                              (ROOT / "bench" / "README.md", "families", families_table()),
                              (ROOT / "bench" / "README.md", "rates", rates_table())):
        if table is not None:
            out[path] = _replace_block(out.get(path, path.read_text()), name, table)
    return out


def readme_examples(text: str) -> str:
    """The README with every <!-- example: mrdesign ... --> block replaced by what the
    command prints now (run in order in one scratch folder with the specs, 80 columns, no
    colour): the examples' outputs come from the code."""
    import os
    import subprocess
    import tempfile

    pattern = re.compile(r"(<!-- example: mrdesign ([^>]*) -->\n```\n\$ [^\n]*\n)(.*?)(```)",
                         re.S)
    with tempfile.TemporaryDirectory() as d:
        os.symlink(ROOT / "specs", Path(d) / "specs")
        env = {**os.environ, "COLUMNS": "80", "NO_COLOR": "1"}

        def run(m):
            r = subprocess.run([sys.executable, "-m", "mrdesign.cli", *m.group(2).split()],
                               cwd=d, env=env, capture_output=True, text=True, check=True)
            body = "\n".join(line.rstrip() for line in r.stdout.splitlines()) + "\n"
            return m.group(1) + body + m.group(4)
        return pattern.sub(run, text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if a file is out of date")
    ap.add_argument("--examples", action="store_true",
                    help="also rerun the README's example commands and write their output")
    args = ap.parse_args()
    if args.examples and not args.check:
        readme = ROOT / "README.md"
        readme.write_text(readme_examples(readme.read_text()))
    stale = []
    for path, text in outputs().items():
        if not path.exists() or path.read_text() != text:
            stale.append(path)
            if not args.check:
                path.write_text(text)
    if args.check and stale:
        print("out of date: " + ", ".join(str(p.relative_to(ROOT)) for p in stale),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

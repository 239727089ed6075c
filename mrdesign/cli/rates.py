"""``mrdesign rates``: which sampling rates does the loop need? γ* of every candidate schedule."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from mrdesign.cli.common import (Executor, Json, ProgressBar, Quiet, err, escape, guard, num,
                                 out, scheduler_option)


def rates(
    spec: Annotated[Path, typer.Argument(metavar="SPEC", help="A spec with a rates: block "
                                         "(docs/spec.md).", show_default=False)],
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PREFIX", help="Write PREFIX.json (every row), PREFIX.csv and "
        "PREFIX.png (with matplotlib) [default: the spec's stem + '-rates']")] = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="Worker processes.")] = 1,
    design: Annotated[int, typer.Option("--design", min=0, metavar="K", help="Also design "
                                        "(synth) the K cheapest schedules of the front and "
                                        "report their verified γ.")] = 0,
    write_specs: Annotated[Optional[Path], typer.Option(
        "--write-specs", metavar="DIR", help="Write the spec of every front schedule into "
                                             "DIR.")] = None,
    as_json: Json = False,
    quiet: Quiet = False,
    executor: Executor = "local",
    scheduler: Annotated[Optional[str], scheduler_option(
        "mrdesign installed; each bound is a task of plain data, no files")] = None,
) -> None:
    """Which rates does the loop need? The optimality bound γ* of every combination of the
    candidate rates in the spec's rates: block, its cost and the Pareto front.

    γ* is the best γ a controller of the design's order reaches on that schedule (attained by
    the bound's controller), so schedules are compared by what they can reach. Every
    combination is measured on one base period (the largest step dividing every candidate
    and every other channel's timing). A schedule that cannot detect or stabilise the plant
    is a row with its reason; a combination whose period M exceeds design.max_period stops
    the study before any solve (exit 2), naming its rates. The number of combinations is the
    product of the candidate lists' lengths (printed before the run); with rates.offsets:
    best, each also tries the offsets of its studied channels.
    Exit 0 when at least one schedule has a γ*, 1 when none has, 2 for a bad spec.
    """
    def run():
        from mrdesign.ratestudy import rates_file

        def announce(n: int, channels: list[str]) -> None:
            if not quiet and not as_json:
                err.print(f"{n} combinations of {', '.join(channels)}")

        show = not quiet and not as_json and err.get().is_terminal
        with ProgressBar(show, 0) as bar:
            if bar.progress:
                bar.phase("bounds")
            doc = rates_file(spec, out_prefix, jobs=jobs, design=design, executor=executor,
                             scheduler=scheduler, write_specs=write_specs, announce=announce,
                             progress=bar.count if show else None)
        if as_json:
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True, default=str) + "\n")
        elif not quiet:
            _render(doc)
        if not any(r["gamma_star"] is not None for r in doc["rows"]):
            raise typer.Exit(1)

    guard(run, as_json)


def _render(doc: dict) -> None:
    t = Table(title=f"mrdesign rates: {escape(doc['spec'])} (base period {doc['base_period']}, "
                    f"{doc['combinations']} combinations, {doc['wall_s']:.1f} s)",
              title_justify="left")
    for col in ("#", "rates", "M", "cost", "γ*", "front", "designed γ", "status"):
        t.add_column(col)
    for r in sorted(doc["rows"], key=lambda r: r["cost"]):
        d = r.get("design")
        t.add_row(str(r["index"]), escape(", ".join(f"{c} {v:g}" for c, v in r["rates"].items())),
                  "—" if r["M"] is None else str(r["M"]), f"{r['cost']:.4g}",
                  num(r["gamma_star"], ".6g"), "[green]●[/]" if r["on_front"] else "",
                  "" if d is None else f"{d['gamma']:.6g}" + ("" if d["verified"] else " ?"),
                  escape(r["status"]) if r["status"] != "ok" else "")
    out.print(t)
    for f in doc["files"]:
        out.print(f"wrote {escape(f)}")

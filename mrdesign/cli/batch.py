"""``mrdesign batch``: a folder of specs designed in parallel, each checked against its expect block."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import (Executor, Json, Quiet, Table, err, escape, guard, num, out,
                                 scheduler_option)


def batch(
    folder: Annotated[Path, typer.Argument(metavar="FOLDER", help="Folder searched "
                                           "recursively for *.yaml and *.yml specs.",
                                           show_default=False)],
    out_dir: Annotated[Path, typer.Option("--out", "-o", metavar="DIR", help="Where each "
                                          "spec's results go (same relative path).")
                       ] = Path("batch-out"),
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", min=1, help="Worker processes "
                                                "[default: the number of CPUs]")] = None,
    junit: Annotated[Optional[Path], typer.Option("--junit", metavar="PATH", help="Write a "
                                                  "JUnit XML report (one testcase per spec)."
                                                  )] = None,
    json_file: Annotated[Optional[Path], typer.Option("--summary", metavar="PATH", help="Write "
                                                      "the summary JSON (one record per spec)."
                                                      )] = None,
    as_json: Json = False,
    quiet: Quiet = False,
    executor: Executor = "local",
    scheduler: Annotated[Optional[str], scheduler_option(
        "mrdesign installed, the same paths to FOLDER and --out, and one thread each; a "
        "spec's starts run one after the other inside its worker")] = None,
) -> None:
    """Design every spec in a folder in parallel and check each one's expect block.

    For each spec: synth (with its verification and the optimality bound), an independent
    analyze of the result, then the expectations (gamma_max, gap_max, stable, lifted_rtol,
    iterations_max; without an expect block a spec passes when its design succeeds and is
    stable). An invalid spec or a crashed worker is an error for that spec only. Exit 0 when
    all pass, 1 when any fails or errors, 2 for bad options or an empty folder.
    """
    def run():
        from mrdesign.batch import junit_xml, run_batch
        from mrdesign.io.results import write_atomic

        from mrdesign.batch import pending_states

        state: dict = {}
        order: list[str] = []
        slots = None

        def table():
            t = Table(title=f"mrdesign batch: {escape(str(folder))}", title_justify="left")
            for col in ("spec", "status", "M", "γ", "γ*", "gap", "time s"):
                t.add_column(col, justify="left" if col in ("spec", "status") else "right")
            colors = {"passed": "green", "failed": "red", "error": "magenta",
                      "running": "yellow", "queued": "dim", "submitted": "dim"}
            waiting = pending_states(order, {r for r, rec in state.items() if rec}, slots)
            for rel, rec in state.items():
                st = rec.get("status") or waiting.get(rel, "queued")
                t.add_row(escape(rel), f"[{colors[st]}]{st}[/]", num(rec.get("M"), "d"),
                          num(rec.get("gamma"), ".5f"), num(rec.get("gamma_bound"), ".5f"),
                          num(rec.get("gap"), ".5f"), num(rec.get("time_s"), ".1f"))
            return t

        live = None
        show = not quiet and out.is_terminal

        def on_start(rels, workers):
            nonlocal live, slots
            order[:] = rels
            slots = workers
            state.update({r: {} for r in rels})
            if show:
                from rich.live import Live
                live = Live(table(), console=out.get(), refresh_per_second=4)
                live.start()

        def on_result(rec):
            state[rec["spec"]] = rec
            if live:
                live.update(table())

        try:
            summary = run_batch(folder, out_dir, jobs, on_result=on_result, on_start=on_start,
                                executor=executor, scheduler=scheduler)
        finally:
            if live:
                live.stop()
        if not show and not quiet and not as_json:
            out.print(table())
        from mrdesign.io.results import json_safe

        text = json.dumps(json_safe(summary), indent=2, sort_keys=True) + "\n"
        payloads = {}
        if json_file is not None:
            payloads[Path(json_file)] = text.encode("utf-8")
        if junit is not None:
            payloads[Path(junit)] = junit_xml(summary)
        if payloads:
            write_atomic(payloads)
        for rec in summary["specs"]:
            if rec["status"] != "passed":
                for msg in rec["messages"]:
                    err.print(f"[bold red]{rec['status']}:[/] {escape(rec['spec'])}: "
                              f"{escape(msg)}", soft_wrap=True)
        ne = summary["error"]
        if as_json:
            sys.stdout.write(text)
        elif not quiet:
            out.print(f"{summary['passed']} passed, {summary['failed']} failed, "
                      f"{ne} error{'' if ne == 1 else 's'} in {summary['wall_s']:.1f} s")
        if summary["interrupted"]:
            wrote = ", ".join(str(p) for p in payloads) or "no summary file asked for"
            err.print(f"[bold red]interrupted[/] after {summary['total']} of "
                      f"{summary['requested']} specs ({escape(wrote)})", soft_wrap=True)
            raise typer.Exit(130)
        if not summary["ok"]:
            raise typer.Exit(1)

    guard(run, as_json)

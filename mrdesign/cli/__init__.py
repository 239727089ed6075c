"""The ``mrdesign`` command line: parses options, calls one library function, renders.

This is the only module that imports typer or rich, and the only one that sets exit codes:
0 success · 1 the design or a check failed · 2 bad input (spec, result file or options).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign import __version__
from mrdesign.errors import MrDesignError

app = typer.Typer(
    name="mrdesign",
    help="Design observer-based controllers for multi-rate systems (sensors and actuators "
         "with different sampling periods) that minimise the l2-induced norm from noise to "
         "the evaluated signal. Exit codes: 0 success, 1 design or check failed, 2 bad input.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
)


class _Console:
    """A rich Console made on first use: a quiet run that succeeds prints nothing, and
    importing rich costs ~20 ms of the paper's ~2.8 s process."""

    def __init__(self, **options):
        self._options, self._console = options, None

    def get(self):
        """The rich Console itself (for rich's own Progress and Live)."""
        if self._console is None:
            from rich.console import Console

            self._console = Console(**self._options)
        return self._console

    def __getattr__(self, name):
        return getattr(self.get(), name)


def escape(text: str) -> str:
    """rich.markup.escape, imported on first use (:class:`_Console`)."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def Table(*args, **kwargs):  # noqa: N802 - stands for rich.table.Table
    """A rich Table, imported on first use (:class:`_Console`)."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


out = _Console(highlight=False)
err = _Console(stderr=True, highlight=False)


def _version(value: bool) -> None:
    if value:
        out.print(f"mrdesign {__version__}")
        raise typer.Exit(0)


@app.callback()
def main(version: Annotated[Optional[bool], typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = None
         ) -> None:
    """mrdesign: multi-rate observer-based controller design."""


def _fail(exc: MrDesignError) -> None:
    for line in exc.lines():
        err.print(f"[bold red]error:[/] {escape(line)}", soft_wrap=True)
    raise typer.Exit(exc.exit_code)


def _guard(fn):
    """Run fn(); library errors become red lines and their exit code, never a traceback."""
    try:
        return fn()
    except MrDesignError as exc:
        _fail(exc)
    except KeyboardInterrupt:
        err.print("[bold red]interrupted[/]")
        raise typer.Exit(130) from None
    except (typer.Exit, typer.Abort):
        raise
    except Exception as exc:  # noqa: BLE001 - the CLI must not print a traceback
        if os.environ.get("MRDESIGN_DEBUG"):
            raise
        err.print(f"[bold red]internal error:[/] {type(exc).__name__}: {escape(str(exc))} "
                  "(set MRDESIGN_DEBUG=1 for the traceback)", soft_wrap=True)
        raise typer.Exit(1) from None


class _ProgressBar:
    """Rich progress bar on stderr with the iteration and current γ (only on a terminal)."""

    def __init__(self, enabled: bool, total: int):
        self.progress = None
        if enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
                TimeElapsedColumn
            self.progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                     MofNCompleteColumn(),
                                     TextColumn("γ = {task.fields[gamma]}"), TimeElapsedColumn(),
                                     console=err.get(), transient=True)
            self.task = self.progress.add_task("Algorithm 1", total=total, gamma="…")

    def __enter__(self):
        if self.progress:
            self.progress.start()
        return self

    def __exit__(self, *exc):
        if self.progress:
            self.progress.stop()

    def __call__(self, i: int, total: int, gamma: float) -> None:
        if self.progress:
            self.progress.update(self.task, completed=i, total=total, gamma=f"{gamma:.6g}")

    def phase(self, text: str) -> None:
        """The label in front of the bar, for the steps after the iterations."""
        if self.progress:
            self.progress.update(self.task, description=text)


def _num(x, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def _kv_table(title: str) -> Table:
    """A two-column (name, value) summary table."""
    t = Table(title=title, show_header=False, title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    return t


def _render_synth(doc: dict) -> None:
    stab, ver = doc["stability"], doc["verification"]
    t = _kv_table(f"mrdesign synth: {escape(doc['spec']['name'])}")
    d = doc["dimensions"]
    t.add_row("plant", f"n = {d['n']}, m = {d['m']}, q = {d['q']}, M = {d['M']}, "
                       f"N_d = {d['N_d']} ({doc['input_model']} input model)")
    t.add_row("γ (certified, Theorem 5.1)", _num(doc["gamma"], ".6f"))
    lifted = ver["lifted_hinf_norm"]
    t.add_row("lifted H∞ norm", "—" if lifted is None else
              f"{lifted:.6f}  (relative difference {_num(ver['relative_difference'], '.1e')})")
    t.add_row("analysis LMI optimum", "—" if ver["gamma_lmi"] is None else
              f"{ver['gamma_lmi']:.6f}  (relative difference "
              f"{_num(ver['gamma_lmi_relative_difference'], '.1e')})")
    b = doc.get("bound")
    if b is not None:
        if not b["applicable"]:
            t.add_row("optimality bound γ*", "not applicable (z depends on the estimation error)")
        elif b["gamma_bound"] is None:
            t.add_row("optimality bound γ*", "[yellow]not reliable[/]: "
                      + escape(b.get("reason", "")))
        else:
            t.add_row("optimality bound γ*", f"{b['gamma_bound']:.6f}  (gap γ/γ* = "
                                             f"{b['gap']:.6f})")
    t.add_row("iterations", f"{doc['iterations']} of {doc['iterations_requested']} "
                            f"({doc['status']}; γ₀ = {doc['gamma_history'][0]:.6f})")
    if doc["status"] != "completed":
        t.add_row("stopped", escape(doc["stop_reason"]))
    t.add_row("ρ(Φ) feedback / observer / loop",
              f"{stab['rho_feedback']:.4g} / {stab['rho_observer']:.4g} / "
              f"{stab['rho_closed_loop']:.4g}  "
              + ("[green]stable[/]" if stab["stable"] else "[red]UNSTABLE[/]"))
    cert = ver["certificate"]
    t.add_row("LMI certificate", f"at γ_c = {_num(cert['gamma'], '.6f')}: max eigenvalue "
                                 f"{_num(cert['lmi_max_eigenvalue'], '.2e')}, min eig P "
                                 f"{_num(cert['P_min_eigenvalue'], '.3g')} "
              + ("[green]valid[/]" if cert["valid"] else "[red]INVALID[/]"))
    t.add_row("verified", "[green]yes[/]" if ver["verified"] else "[red]no[/]")
    kernel = doc.get("solver", {}).get("barrier_kernel")
    t.add_row("time", f"{doc['timings']['total_s']:.2f} s" + (
        "  [dim](numpy kernels: the C extension is not built, or MRDESIGN_KERNEL=numpy)[/]"
        if kernel == "numpy" else ""))
    for kind, path in doc["files"].items():
        t.add_row(f"wrote {kind}", escape(path))
    out.print(t)


@app.command()
def synth(
    spec: Annotated[Path, typer.Argument(help="The YAML spec (see SPEC.md / README).",
                                         show_default=False)],
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", help="Prefix of the result files PREFIX.npz and PREFIX.json "
                            "[default: the spec's file stem, in the current directory]")] = None,
    iterations: Annotated[Optional[int], typer.Option(
        "--iterations", "-n", min=0, help="Override design.iterations (i_max of Algorithm 1).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no summary; "
                                        "only errors.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result JSON to stdout "
                                          "instead of the summary.")] = False,
    check: Annotated[bool, typer.Option("--check", help="Check the spec's expect block; exit 1 "
                                        "when an expectation is not met.")] = False,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="Write gamma_history.png into "
                                                 "this folder (needs matplotlib).")] = None,
    no_bound: Annotated[bool, typer.Option("--no-bound", help="Skip the optimality bound "
                                           "(METHOD §10) and the gap γ/γ*.")] = False,
    workers: Annotated[Optional[int], typer.Option(
        "--workers", "-w", min=1, help="Processes for Problem 1's independent blocks "
                                       "[default: the CPUs when M·N_d >= 100, else 1]; the "
                                       "result does not depend on it.")] = None,
) -> None:
    """Design the gains F_k, L_k by Algorithm 1 and write PREFIX.npz and PREFIX.json.

    Reads and validates SPEC (every problem is listed, exit 2), runs Algorithm 1 (Theorems
    5.2/5.3 for the initial gains, then analysis and Problem 1 alternately), verifies the result
    (monodromy radii, the LMI certificate in numpy, the lifted H∞ norm) and writes the files
    atomically. Exit 1 when a solver fails, the design does not verify, or --check fails.
    """
    def run():
        from mrdesign.api import synth_file
        from mrdesign.checks.expect import check_expectations
        from mrdesign.spec import load_spec

        total = load_spec(spec).design.iterations if iterations is None else iterations
        show = not quiet and not as_json and err.is_terminal
        seen: dict = {}

        def progress(i, n, gamma):
            seen.update(i=i, gamma=gamma)
            bar(i, n, gamma)

        try:
            with _ProgressBar(show, total) as bar:
                s, result, doc = synth_file(spec, out_prefix, iterations, not no_bound, plot,
                                            progress, workers, bar.phase)
        except KeyboardInterrupt:
            best = (f"best γ so far {seen['gamma']:.6g} at iteration {seen['i']}"
                    if seen else "before the first iteration")
            err.print(f"[bold red]interrupted[/] {best}; no file written", soft_wrap=True)
            raise typer.Exit(130) from None
        if as_json:
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        elif not quiet:
            _render_synth(doc)
        code = 0
        if result.status == "stopped_early":
            err.print("[yellow]warning:[/] stopped early: " + escape(result.stop_reason),
                      soft_wrap=True)
        if not result.ok:
            err.print("[bold red]error:[/] the design did not verify: "
                      + escape(_verification_problem(doc)), soft_wrap=True)
            code = 1
        if check:
            failures, notes = check_expectations(s.expect, doc)
            for line in notes:
                err.print(f"[yellow]note:[/] {escape(line)}", soft_wrap=True)
            for line in failures:
                err.print(f"[bold red]check failed:[/] {escape(line)}", soft_wrap=True)
            if failures:
                code = 1
            elif not quiet and not as_json:
                out.print(f"[green]expectations met[/] ({len(s.expect)} checked)")
        if code:
            raise typer.Exit(code)

    _guard(run)


@app.command()
def analyze(
    gains: Annotated[Path, typer.Option("--gains", "-g", help="A design NPZ (from synth).",
                                        show_default=False)],
    spec: Annotated[Optional[Path], typer.Option(
        "--spec", help="Evaluate the gains on the plant and schedule of this spec instead "
                       "(same M and dimensions), e.g. a perturbed plant.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout "
                                          "instead of the table.")] = False,
    out_file: Annotated[Optional[Path], typer.Option("--out", "-o", help="Also write the JSON "
                                                     "report to this file.")] = None,
    rtol: Annotated[float, typer.Option(help="Largest accepted relative difference between "
                                        "the LMI γ and the lifted H∞ norm.", min=0.0)] = 1e-4,
) -> None:
    """Verify a design from its NPZ alone, independently of how it was made.

    Reports the spectral radii of the monodromy matrices of A_k - B_k F_k, A_k - L_k C_k and
    the closed loop, the Theorem 5.1 γ (a periodic LMI certificate checked by numpy
    eigenvalues, and the LMI optimum), the l2-induced norm of the lifted system (SLICOT
    AB13DD), their relative difference, the certificate's eigenvalue margin, and which sensors
    are read and which actuators updated at each k. Exit 1 when the loop is not stable, the
    LMI is infeasible or the two γ differ by more than --rtol; 2 for an unreadable, truncated
    or inconsistent NPZ.
    """
    def run():
        from mrdesign.api import analyze_file
        from mrdesign.io.results import write_atomic

        d, report, used = analyze_file(gains, spec, rtol)
        from mrdesign.io.results import json_safe
        doc = json_safe({"gains": str(gains), "evaluated_on": used,
                         "mrdesign_version": __version__, "gamma_stored": d.gamma,
                         **report.to_dict()})
        text = json.dumps(doc, indent=2, sort_keys=True) + "\n"
        if out_file is not None:
            write_atomic({Path(out_file): text.encode("utf-8")})
        if as_json:
            sys.stdout.write(text)
        else:
            _render_analyze(doc)
        for line in report.problems:
            err.print(f"[bold red]check failed:[/] {escape(line)}", soft_wrap=True)
        if not report.ok:
            raise typer.Exit(1)

    _guard(run)


def _render_analyze(doc: dict) -> None:
    st, cert = doc["stability"], doc["certificate"]
    t = _kv_table(f"mrdesign analyze: {escape(doc['gains'])}")
    t.add_row("evaluated on", escape(doc["evaluated_on"]))
    t.add_row("ρ(Φ) A-BF / A-LC / loop",
              f"{_num(st['rho_feedback'], '.4g')} / {_num(st['rho_observer'], '.4g')} / "
              f"{st['rho_closed_loop']:.4g}"
              + ("  [green]stable[/]" if st["stable"] else "  [red]UNSTABLE[/]"))
    t.add_row("γ (Theorem 5.1, certified)", _num(doc["gamma"], ".6f"))
    t.add_row("γ (analysis LMI optimum)", f"{_num(doc['gamma_lmi'], '.6f')}  "
                                          f"({doc['lmi_status']})")
    t.add_row("lifted H∞ norm (AB13DD)", _num(doc["lifted_hinf_norm"], ".6f"))
    t.add_row("relative difference", f"{_num(doc['relative_difference'], '.2e')}  "
                                      f"(--rtol {doc['rtol']:g})")
    t.add_row("certificate margin", f"largest eigenvalue of (A) "
                                     f"{_num(cert['lmi_max_eigenvalue'], '.3e')}, "
                                     f"smallest of P {_num(cert['P_min_eigenvalue'], '.3g')}")
    t.add_row("γ stored in the NPZ", f"{doc['gamma_stored']:.6f}")
    out.print(t)
    sched = Table(title="schedule over one period", title_justify="left")
    sched.add_column("k", justify="right")
    sched.add_column("sensors read")
    sched.add_column("actuators updated")
    for row in doc["schedule"]:
        sched.add_row(str(row["k"]), ", ".join(row["read"]) or "—",
                      ", ".join(row["updated"]) or "—")
    out.print(sched)
    out.print("[green]verified[/]" if doc["ok"] else "[red]not verified[/]")


@app.command()
def batch(
    folder: Annotated[Path, typer.Argument(help="Folder searched recursively for *.yaml specs.",
                                           show_default=False)],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Where each spec's results go "
                                          "(same relative path).")] = Path("batch-out"),
    jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", min=1, help="Worker processes "
                                                "[default: the number of CPUs]")] = None,
    junit: Annotated[Optional[Path], typer.Option("--junit", help="Write a JUnit XML report "
                                                  "(one testcase per spec).")] = None,
    json_file: Annotated[Optional[Path], typer.Option("--json", help="Write the summary JSON "
                                                      "(one record per spec).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No live table; only the final "
                                        "line.")] = False,
    executor: Annotated[str, typer.Option("--executor", help="local (worker processes on "
                                          "this machine) or dask (an existing Dask cluster, "
                                          "see --scheduler).",
                                          autocompletion=lambda: ["local", "dask"])] = "local",
    scheduler: Annotated[Optional[str], typer.Option(
        "--scheduler", help="Address of the Dask scheduler for --executor dask, e.g. "
                            "tcp://10.0.0.5:8786. Its workers need mrdesign installed and "
                            "the same paths to FOLDER and --out.")] = None,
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

        state: dict = {}

        def table():
            t = Table(title=f"mrdesign batch: {escape(str(folder))}", title_justify="left")
            for col in ("spec", "status", "M", "γ", "γ*", "gap", "time s"):
                t.add_column(col, justify="left" if col in ("spec", "status") else "right")
            colors = {"passed": "green", "failed": "red", "error": "magenta",
                      "running": "yellow"}
            for rel, rec in state.items():
                st = rec.get("status", "running")
                t.add_row(escape(rel), f"[{colors[st]}]{st}[/]", _num(rec.get("M"), "d"),
                          _num(rec.get("gamma"), ".5f"), _num(rec.get("gamma_bound"), ".5f"),
                          _num(rec.get("gap"), ".5f"), _num(rec.get("time_s"), ".1f"))
            return t

        live = None
        show = not quiet and out.is_terminal

        def on_start(rels):
            nonlocal live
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
        if not show and not quiet:
            out.print(table())
        payloads = {}
        if json_file is not None:
            from mrdesign.io.results import json_safe
            payloads[Path(json_file)] = (json.dumps(json_safe(summary), indent=2, sort_keys=True)
                                         + "\n").encode("utf-8")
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
        out.print(f"{summary['passed']} passed, {summary['failed']} failed, "
                  f"{ne} error{'' if ne == 1 else 's'} in {summary['wall_s']:.1f} s")
        if not summary["ok"]:
            raise typer.Exit(1)

    _guard(run)


@app.command()
def bound(
    spec: Annotated[Path, typer.Argument(help="The YAML spec.", show_default=False)],
    direct: Annotated[bool, typer.Option("--direct", help="Allow controllers with a direct "
                                         "term u = ... + D_k y (a lower bound still).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result JSON on stdout.")
                       ] = False,
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", help="Write the optimal controller as PREFIX.npz (Ac, Bc, Cc, Dc and "
                            "the plant; `mrdesign analyze` reads it) and PREFIX.json.")] = None,
) -> None:
    """The best γ* any periodic controller of the design plant's order can reach with the same
    sensing and actuation schedule (one convex SDP, METHOD §10).

    Every observer-based design is such a controller, so γ(Algorithm 1) >= γ* and γ/γ* is the
    design's optimality gap. The optimal controller is recovered from the SDP and its closed
    loop checked by the lifted H∞ norm (within 1e-3). Exit 1 when the SDP fails or the check
    does not pass; 2 when the bound does not apply (z depends on the estimation error).
    """
    def run():
        from mrdesign.api import bound_file
        from mrdesign.lmi.bound import BoundNotApplicable

        from mrdesign.io.results import json_safe
        doc, r, files = bound_file(spec, direct, out_prefix)
        doc = json_safe(doc)
        if not doc["applicable"]:
            raise BoundNotApplicable(doc["reason"])
        if as_json:
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        elif doc["gamma_bound"] is not None:
            kind = "with a direct term" if direct else "strictly proper"
            out.print(f"γ* = [bold]{doc['gamma_bound']:.6f}[/] (best periodic controller of "
                      f"order N_d, {kind}); its recovered controller reaches "
                      f"{doc['controller_lifted_hinf_norm']:.6f} (lifted H∞ norm)")
            for f in files:
                out.print(f"wrote {escape(str(f))}")
        if doc["gamma_bound"] is None:
            err.print(f"[bold red]error:[/] bound not reliable: {escape(doc['reason'])}",
                      soft_wrap=True)
            raise typer.Exit(1)

    _guard(run)


@app.command()
def simulate(
    gains: Annotated[Path, typer.Option("--gains", "-g", help="A design NPZ (from synth).",
                                        show_default=False)],
    steps: Annotated[Optional[int], typer.Option(min=1, max=10_000_000,
                                                 help="Horizon [default: the spec's "
                                                 "simulation.steps, 600]")] = None,
    seed: Annotated[Optional[int], typer.Option(min=0, help="Noise seed [default: the "
                                                "spec's simulation.seed]")] = None,
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", help="Prefix of the trace files TRACE.npz (or .csv) and TRACE.json "
                            "[default: the NPZ's stem + '-trace']")] = None,
    csv: Annotated[bool, typer.Option("--csv", help="Write the trace as CSV instead of NPZ.")
                   ] = False,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="Write PNG figures into this "
                                                 "folder (needs matplotlib).")] = None,
    zero_initial: Annotated[bool, typer.Option("--zero-initial", help="Start from x(0) = "
                                               "x̂(0) = 0 (then Gsim < γ must hold).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary JSON on stdout.")
                       ] = False,
) -> None:
    """Simulate the multi-rate loop step by step and report Gsim = ‖z‖₂ / ‖d‖₂.

    Uses the spec stored in the NPZ: its simulation block (the paper's run by default:
    x(0) = [3, 3, 3], x̂(0) = 0, dv ~ N(0, 0.1²), dw ~ N(0, 0.05²), noise off after k = 500,
    600 steps). A sensor's sample exists only when it is read (NaN in the trace otherwise), an
    actuator changes only when it is updated. --plot DIR writes gamma_history.png, states.png
    (estimates dashed), errors.png and schedule.png.
    """
    def run():
        from mrdesign.api import plot_design, simulate_file
        from mrdesign.io.results import json_safe, write_trace

        d, spec, trace = simulate_file(gains, steps, seed, zero_initial)
        if plot is not None:
            from mrdesign.io.plots import require_matplotlib
            require_matplotlib()  # fail before writing anything
        prefix = out_prefix if out_prefix is not None else \
            str(Path(gains).with_suffix("")) + "-trace"
        extra = {"gains": str(gains), "gamma": d.gamma, "zero_initial": zero_initial}
        _, _, doc = write_trace(trace, prefix, spec, csv, extra)
        figures = [str(f) for f in plot_design(d, spec, trace, plot)] if plot else []
        if as_json:
            sys.stdout.write(json.dumps(json_safe({**doc, "figures": figures}), indent=2,
                                        sort_keys=True) + "\n")
            return
        out.print(f"Gsim = ‖z‖₂/‖d‖₂ = [bold]{doc['gsim']:.4f}[/] over {doc['steps']} steps "
                  f"(seed {doc['seed']}); γ = {d.gamma:.4f}")
        for f in doc["files"].values():
            out.print(f"wrote {escape(str(f))}")
        for f in figures:
            out.print(f"wrote {escape(str(f))}")

    _guard(run)


@app.command()
def schema(
    out_file: Annotated[Optional[Path], typer.Option("--out", "-o", help="Write the schema to "
                                                     "this file instead of stdout.")] = None,
) -> None:
    """Print the JSON Schema of the spec format (for editors and other tools).

    It is generated from the tables the spec loader uses, so it never disagrees with it on
    keys, types, choices and ranges; cross-field rules (matrix shapes, one channel per row
    of C, the schedule period limit) are checked by the loader only. The committed copy is
    `schema/spec.schema.json`; a spec's first line
    `# yaml-language-server: $schema=PATH` makes VS Code and other editors use it.
    """
    def run():
        from mrdesign.io.results import write_atomic
        from mrdesign.spec.schema import schema_text

        text = schema_text()
        if out_file is None:
            sys.stdout.write(text)
        else:
            write_atomic({out_file: text.encode("utf-8")})
            err.print(f"wrote {escape(str(out_file))}")

    _guard(run)


@app.command()
def new(
    path: Annotated[Path, typer.Argument(help="The spec file to write (.yaml).",
                                         show_default=False)],
    states: Annotated[int, typer.Option("--states", "-n", min=1, help="States n.")] = 3,
    inputs: Annotated[int, typer.Option("--inputs", "-m", min=1, help="Inputs m (actuators)."
                                        )] = 2,
    outputs: Annotated[int, typer.Option("--outputs", "-q", min=1, help="Outputs q (sensors)."
                                         )] = 2,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented template spec to start from.

    The template validates and designs as written (a placeholder plant with one unstable
    mode, sensors at periods 1, 2, 4, actuators at 1, 3); replace the plant and the
    schedule with yours. Refuses to overwrite a file unless --force.
    """
    def run():
        from mrdesign.spec.template import write_template

        p = write_template(path, states, inputs, outputs, force)
        out.print(f"wrote {escape(str(p))}; next: mrdesign synth {escape(str(p))}")

    _guard(run)


@app.command()
def export(
    gains: Annotated[Path, typer.Argument(help="A design NPZ (synth) or controller NPZ "
                                          "(bound --out).", show_default=False)],
    to: Annotated[str, typer.Option("--to", "-t", help="mat (MATLAB), control "
                                    "(python-control state-space matrices) or json.",
                                    show_default=False,
                                    autocompletion=lambda: ["mat", "control", "json"])],
    out_file: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="Output file [default: GAINS with .mat, .control.npz or "
                            ".gains.json]")] = None,
) -> None:
    """Export a design for MATLAB, python-control or other tools.

    **mat**: F (m x N_d x M) and L (N_d x q x M) with `F(:,:,k+1)` = F_k, the design plant
    (Ak, Bk, B2k, Ck, Dk), E1k, E2k, the schedules S and T, gamma and gamma_history.
    **control**: the cyclic (LTI) closed loop and controller as state-space matrices
    (load them with `mrdesign.io.export.load_control`). **json**: the same as plain lists.
    """
    def run():
        from mrdesign.io.export import export_file

        path = export_file(gains, to, out_file)
        out.print(f"wrote {escape(str(path))}")

    _guard(run)


def _verification_problem(doc: dict) -> str:
    ver, stab = doc["verification"], doc["stability"]
    if not stab["stable"]:
        return f"closed loop not stable (ρ = {stab['rho_closed_loop']:.4g})"
    if not ver["certificate"]["valid"]:
        return (f"no LMI certificate within {ver['rtol']:g} of the lifted norm "
                f"{_num(ver['lifted_hinf_norm'], '.6g')} (solver status "
                f"{ver['certificate']['solver_status']}, max eigenvalue "
                f"{_num(ver['certificate']['lmi_max_eigenvalue'], '.2e')})")
    if not ver["peak_check"]:
        return "the lifted H∞ norm is not attained at its reported peak frequency"
    return (f"certified γ {doc['gamma']:.6g} and lifted norm {ver['lifted_hinf_norm']} differ "
            f"by {ver['relative_difference']:.2e} > {ver['rtol']:g}")


def run() -> None:
    """The ``mrdesign`` command: :data:`app`, then an immediate exit once stdout and stderr are
    flushed. Every file has been written (atomically) and closed, and every worker pool shut
    down, by the time ``app`` returns; what the immediate exit skips is the interpreter's
    teardown of numpy, scipy, Clarabel and their BLAS thread pools, 60-80 ms of every command.
    Tests and library use call :data:`app` itself."""
    try:
        app()
        code = 0
    except SystemExit as exc:
        code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):    # a closed pipe (`mrdesign ... | head`)
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()

"""``mrdesign synth``: design by Algorithm 1 and write the result files."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import (Json, ProgressBar, Quiet, err, escape, guard, kv_table, num, out,
    seconds)


def _render_synth(doc: dict) -> None:
    stab, ver = doc["stability"], doc["verification"]
    t = kv_table(f"mrdesign synth: {escape(doc['spec']['name'])}")
    d = doc["dimensions"]
    h = doc["sample_time"]
    M_text = f"{d['M']} steps" if h is None else f"{d['M']}{seconds(d['M'], h)}"
    t.add_row("plant", f"n = {d['n']}, m = {d['m']}, q = {d['q']}, M = {M_text}, "
                       f"N_d = {d['N_d']} ({doc['input_model']} input model)")
    models = doc.get("models")
    if models:
        t.add_row(f"γ (certified, worst of {len(models)} models)",
                  f"{num(doc['gamma'], '.6f')}  ({escape(doc['worst_model'])})")
        t.add_row("models", ", ".join(
            f"{escape(m['name'])} {num(m['gamma'], '.6g')}"
            + (" [green]verified[/]" if m["verified"] else " [red]not verified[/]")
            for m in models))
    else:
        t.add_row("γ (certified, Theorem 5.1)", num(doc["gamma"], ".6f"))
    lifted = ver["lifted_hinf_norm"]
    t.add_row("lifted H∞ norm", "—" if lifted is None else
              f"{lifted:.6f}  (relative difference {num(ver['relative_difference'], '.1e')})")
    t.add_row("analysis LMI optimum", "—" if ver["gamma_lmi"] is None else
              f"{ver['gamma_lmi']:.6f}  (relative difference "
              f"{num(ver['gamma_lmi_relative_difference'], '.1e')})")
    b = doc.get("bound")
    if b is not None:
        if not b["applicable"]:
            t.add_row("optimality bound γ*", "not applicable (z depends on the estimation error)")
        elif b["gamma_bound"] is None:
            t.add_row("optimality bound γ*", "[yellow]not reliable[/]: "
                      + escape(b.get("reason", "")))
        elif b.get("models"):
            t.add_row("family lower bound max γ*",
                      f"{b['gamma_bound']:.6f} ({escape(b['model'])}; price of robustness "
                      f"γ/γ* = {b['gap']:.6f})")
        else:
            t.add_row("optimality bound γ*", f"{b['gamma_bound']:.6f}  (gap γ/γ* = "
                                             f"{b['gap']:.6f})")
    t.add_row("iterations", f"{doc['iterations']} of {doc['iterations_requested']} "
                            f"({doc['status']}; γ₀ = {doc['gamma_history'][0]:.6f})")
    if doc["status"] != "completed":
        t.add_row("stopped", escape(doc["stop_reason"]))
    if doc.get("starts"):
        st = doc["starts"]
        t.add_row("starts", f"{len(st['runs'])}: kept start {st['kept']}; γ " + ", ".join(
            "—" if r["gamma"] is None else f"{r['gamma']:.6g}" + ("" if r["verified"] else "?")
            for r in st["runs"]))
    t.add_row("ρ(Φ) per period, F / L / loop",
              f"{stab['rho_feedback']:.4g} / {stab['rho_observer']:.4g} / "
              f"{stab['rho_closed_loop']:.4g}  "
              + ("[green]stable[/]" if stab["stable"] else "[red]UNSTABLE[/]"))
    req = doc.get("max_rho")
    if req is not None:
        t.add_row("design.max_rho", f"ρ(Φ) = {req['rho']:.4g} "
                  + (f"< {req['required']:g} [green]met[/]" if req["met"] else
                     f">= {req['required']:g} [red]NOT MET[/]"))
    cert = ver["certificate"]
    t.add_row("LMI certificate", f"at γ_c = {num(cert['gamma'], '.6f')}: max eigenvalue "
                                 f"{num(cert['lmi_max_eigenvalue'], '.2e')}, min eig P "
                                 f"{num(cert['P_min_eigenvalue'], '.3g')} "
              + ("[green]valid[/]" if cert["valid"] else "[red]INVALID[/]"))
    t.add_row("verified", "[green]yes[/]" if doc["ok"] else "[red]no[/]")
    kernel = doc.get("solver", {}).get("barrier_kernel")
    t.add_row("time", f"{doc['timings']['total_s']:.2f} s" + (
        "  [dim](numpy kernels: the C extension is not built, or MRDESIGN_KERNEL=numpy)[/]"
        if kernel == "numpy" else ""))
    for kind, path in doc["files"].items():
        t.add_row(f"wrote {kind}", escape(path))
    out.print(t)


def synth(
    spec: Annotated[Path, typer.Argument(metavar="SPEC", help="The YAML spec (docs/spec.md).",
                                         show_default=False)],
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PREFIX",
        help="Prefix of the result files PREFIX.npz and PREFIX.json; a folder (existing, or "
             "ending in /) takes the spec's file stem [default: the spec's file stem, in the "
             "current directory]")] = None,
    iterations: Annotated[Optional[int], typer.Option(
        "--iterations", "-n", min=0, help="Override design.iterations (i_max of Algorithm 1).")
    ] = None,
    quiet: Quiet = False,
    as_json: Json = False,
    check: Annotated[bool, typer.Option("--check", help="Check the spec's expect block; exit 1 "
                                        "when an expectation is not met.")] = False,
    plot: Annotated[Optional[Path], typer.Option("--plot", metavar="DIR", help="Write "
                                                 "gamma_history.png into this folder (needs "
                                                 "matplotlib).")] = None,
    no_bound: Annotated[bool, typer.Option("--no-bound", help="Skip the optimality bound "
                                           "(docs/method.md §10) and the gap γ/γ*.")] = False,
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
        if total == "auto":
            from mrdesign.settings import DEFAULTS

            total = DEFAULTS.algorithm.auto_max_iterations
        show = not quiet and not as_json and err.is_terminal
        seen: dict = {}

        def progress(i, n, gamma):
            seen.update(i=i, gamma=gamma)
            bar(i, n, gamma)

        try:
            with ProgressBar(show, total) as bar:
                s, result, doc = synth_file(spec, out_prefix, iterations, not no_bound, plot,
                                            progress, workers, bar.phase)
        except KeyboardInterrupt:
            best = (f"best γ so far {seen['gamma']:.6g} at iteration {seen['i']}"
                    if seen else "before the first iteration")
            err.print(f"[bold red]interrupted[/] {best}; no file written", soft_wrap=True)
            raise typer.Exit(130) from None
        if check:
            failures, notes = check_expectations(s.expect, doc)
            doc["check"] = {"passed": not failures, "failed": failures, "notes": notes,
                            "checked": len(s.expect)}
        if as_json:
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        elif not quiet:
            _render_synth(doc)
        code = 0
        if result.status == "interrupted":
            err.print(f"[bold red]interrupted:[/] {escape(result.stop_reason)}; "
                      f"{'verified' if result.ok else 'NOT verified'}, written to "
                      f"{escape(doc['files']['npz'])}", soft_wrap=True)
            raise typer.Exit(130)
        if result.status == "stopped_early":
            err.print("[yellow]warning:[/] stopped early: " + escape(result.stop_reason),
                      soft_wrap=True)
        if not result.ok:
            err.print("[bold red]error:[/] the design did not verify: "
                      + escape(_verification_problem(doc)), soft_wrap=True)
            code = 1
        if check:
            failures, notes = doc["check"]["failed"], doc["check"]["notes"]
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

    guard(run, as_json)


def _verification_problem(doc: dict) -> str:
    ver, stab = doc["verification"], doc["stability"]
    if not stab["stable"]:
        return f"closed loop not stable (ρ = {stab['rho_closed_loop']:.4g})"
    if not ver["certificate"]["valid"]:
        return (f"no LMI certificate within {ver['rtol']:g} of the lifted norm "
                f"{num(ver['lifted_hinf_norm'], '.6g')} (solver status "
                f"{ver['certificate']['solver_status']}, max eigenvalue "
                f"{num(ver['certificate']['lmi_max_eigenvalue'], '.2e')})")
    if not ver["peak_check"]:
        return "the lifted H∞ norm is not attained at its reported peak frequency"
    return (f"certified γ {doc['gamma']:.6g} and lifted norm {ver['lifted_hinf_norm']} differ "
            f"by {ver['relative_difference']:.2e} > {ver['rtol']:g}")

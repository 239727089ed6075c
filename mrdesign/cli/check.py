"""``mrdesign analyze`` and ``mrdesign bound``: verify a design; the optimality bound γ*."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign import __version__
from mrdesign.settings import DEFAULTS
from mrdesign.cli.common import (Design, Gains, Json, Quiet, Table, design_path, err, escape,
                                 guard, kv_table, num, out, write_or_print)


def analyze(
    design: Design = None,
    gains: Gains = None,
    spec: Annotated[Optional[Path], typer.Option(
        "--spec", metavar="SPEC", help="Evaluate the gains on the plant and schedule of this "
                                       "spec instead (same M and dimensions), e.g. a "
                                       "perturbed plant.")] = None,
    as_json: Json = False,
    out_file: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PATH", help="Also write the JSON report to this file ('-': "
                                            "stdout).")] = None,
    rtol: Annotated[float, typer.Option(
        help="Largest accepted relative difference between the LMI γ and the lifted H∞ "
             "norm.", min=0.0)] = DEFAULTS.verify.analyze_rtol,
    quiet: Quiet = False,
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
    path = design_path(design, gains)

    def run():
        from mrdesign.api import analyze_file
        from mrdesign.io.results import json_safe

        d, report, used = analyze_file(path, spec, rtol)
        doc = json_safe({"gains": str(path), "evaluated_on": used,
                         "mrdesign_version": __version__, "gamma_stored": d.gamma,
                         **report.to_dict()})
        text = json.dumps(doc, indent=2, sort_keys=True) + "\n"
        if out_file is not None:
            write_or_print(out_file, text.encode("utf-8"))
        if as_json and out_file != "-":
            sys.stdout.write(text)
        elif not quiet and out_file != "-":
            _render_analyze(doc)
        for line in report.problems:
            err.print(f"[bold red]check failed:[/] {escape(line)}", soft_wrap=True)
        if not report.ok:
            raise typer.Exit(1)

    guard(run, as_json)


def _render_analyze(doc: dict) -> None:
    st, cert = doc["stability"], doc["certificate"]
    t = kv_table(f"mrdesign analyze: {escape(doc['gains'])}")
    t.add_row("evaluated on", escape(doc["evaluated_on"]))
    t.add_row("ρ(Φ) per period, A-BF / A-LC / loop",
              f"{num(st['rho_feedback'], '.4g')} / {num(st['rho_observer'], '.4g')} / "
              f"{st['rho_closed_loop']:.4g}"
              + ("  [green]stable[/]" if st["stable"] else "  [red]UNSTABLE[/]"))
    models = doc.get("models")
    if models:
        t.add_row(f"γ (certified, worst of {len(models)} models)",
                  f"{num(doc['gamma'], '.6f')}  ({escape(doc['worst_model'])})")
        t.add_row("models", ", ".join(
            f"{escape(m['name'])} " + (num(m["gamma"], ".6g") if m["gamma"] is not None
                                      else f"exact norm {num(m['lifted_hinf_norm'], '.6g')}")
            + (" [green]verified[/]" if m["ok"] else " [red]not verified[/]") for m in models))
    else:
        t.add_row("γ (Theorem 5.1, certified)", num(doc["gamma"], ".6f"))
    t.add_row("γ (analysis LMI optimum)", f"{num(doc['gamma_lmi'], '.6f')}  "
                                          f"({doc['lmi_status']})")
    t.add_row("lifted H∞ norm (AB13DD)", num(doc["lifted_hinf_norm"], ".6f"))
    t.add_row("relative difference", f"{num(doc['relative_difference'], '.2e')}  "
                                      f"(--rtol {doc['rtol']:g})")
    t.add_row("certificate margin", f"largest eigenvalue of (A) "
                                     f"{num(cert['lmi_max_eigenvalue'], '.3e')}, "
                                     f"smallest of P {num(cert['P_min_eigenvalue'], '.3g')}")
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


def bound(
    spec: Annotated[Path, typer.Argument(metavar="SPEC", help="The YAML spec (docs/spec.md).",
                                         show_default=False)],
    direct: Annotated[bool, typer.Option("--direct", help="Allow controllers with a direct "
                                         "term u = ... + D_k y (a lower bound still).")] = False,
    as_json: Json = False,
    out_prefix: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PREFIX",
        help="Write the optimal controller as PREFIX.npz (Ac, Bc, Cc, Dc and the plant; "
             "analyze, simulate and export read it) and PREFIX.json.")] = None,
    quiet: Quiet = False,
) -> None:
    """The best γ* any periodic controller of the design plant's order can reach with the same
    sensing and actuation schedule (one convex SDP, docs/method.md §10).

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
        elif doc["gamma_bound"] is not None and not quiet:
            kind = "with a direct term" if direct else "strictly proper"
            gb, sdp = doc["gamma_bound"], doc["gamma_sdp"]
            lo, hi = sorted((gb, sdp))
            out.print(f"γ* = [bold]{gb:.6f}[/] (best periodic controller of order N_d, {kind}): "
                      f"attained by its recovered controller (lifted H∞ norm); the best γ is "
                      f"in [{lo:.6f}, {hi:.6f}], the other end the SDP's value (equal up to "
                      f"the SDP's margin and tolerance: relative difference "
                      f"{abs(sdp - gb) / gb:.1e})")
            for f in files:
                out.print(f"wrote {escape(str(f))}")
        if doc["gamma_bound"] is None:
            err.print(f"[bold red]error:[/] bound not reliable: {escape(doc['reason'])}",
                      soft_wrap=True)
            raise typer.Exit(1)

    guard(run, as_json)

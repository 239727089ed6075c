"""``mrdesign export``: a design for MATLAB, python-control or other tools."""

from __future__ import annotations

import hashlib
import json
import sys
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import (Design, Gains, Json, Quiet, click_errors, design_path, escape,
    guard, out, write_or_print)


def export(
    design: Design = None,
    to: Annotated[str, typer.Option("--to", "-t", help="mat (MATLAB), control "
                                    "(python-control state-space matrices) or json "
                                    "[required].", show_default=False,
                                    autocompletion=lambda: ["mat", "control", "json"])] = "",
    out_file: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PATH", help="Output file ('-': stdout) [default: DESIGN with "
                                            ".mat, .control.npz or .gains.json]")] = None,
    gains: Gains = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Export a design for MATLAB, python-control or other tools.

    **mat**: F (m x N_d x M) and L (N_d x q x M) with `F(:,:,k+1)` = F_k, the design plant
    (Ak, Bk, B2k, Ck, Dk), E1k, E2k, the schedules S and T, gamma and gamma_history.
    **control**: the cyclic (LTI) closed loop and controller as state-space matrices
    (load them with `mrdesign.io.export.load_control`). **json**: the same as plain lists.
    --json prints what was written: {"ok", "design", "format", "file", "bytes", "sha256"}.
    """
    path = design_path(design, gains)
    if not to:
        raise click_errors.UsageError("missing --to: mat, control or json")
    if as_json and out_file == "-":
        raise click_errors.UsageError("--json and --out - would both write to stdout; "
                                      "give --out a file")

    def run():
        from mrdesign.io.export import export_bytes

        data, target = export_bytes(path, to, out_file)
        write_or_print(target, data)
        if as_json:
            doc = {"ok": True, "design": str(path), "format": to, "file": str(target),
                   "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        elif not quiet and str(target) != "-":
            out.print(f"wrote {escape(str(target))}")

    guard(run, as_json)

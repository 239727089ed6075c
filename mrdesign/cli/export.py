"""``mrdesign export``: a design for MATLAB, python-control or other tools."""

from __future__ import annotations

import json
import sys
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import (Design, Gains, Json, Quiet, click_errors, design_path, escape,
    guard, out, write_or_print)


def export(
    design: Design = None,
    to: Annotated[str, typer.Option("--to", "-t", help="mat (MATLAB), control "
                                    "(python-control state-space matrices), json, c (C99 "
                                    "NAME.h and NAME.c) or python (NAME.py) [required].",
                                    show_default=False,
                                    autocompletion=lambda: ["mat", "control", "json", "c",
                                                            "python"])] = "",
    out_file: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PATH", help="Output file ('-': stdout), or DIR/NAME for c and "
                                            "python [default: DESIGN with .mat, .control.npz, "
                                            ".gains.json; its stem for c and python]")] = None,
    gains: Gains = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Export a design for MATLAB, python-control or other tools.

    **mat**: F (m x N_d x M) and L (N_d x q x M) with `F(:,:,k+1)` = F_k, the design plant
    (Ak, Bk, B2k, Ck, Dk), E1k, E2k, the schedules S and T, gamma and gamma_history.
    **control**: the cyclic (LTI) closed loop and controller as state-space matrices
    (load them with `mrdesign.io.export.load_control`). **json**: the same as plain lists.
    **c**: the controller as C99 code, NAME.h and NAME.c (NAME_init, NAME_step: one call per
    base step, y in, u out, as `mrdesign simulate` runs it); **python**: the same as a
    dependency-free class. --json prints what was written: {"ok", "design", "format", "files":
    [{"file", "bytes", "sha256"}]} (with "file", "bytes", "sha256" of a single file).
    """
    path = design_path(design, gains)
    if not to:
        raise click_errors.UsageError("missing --to: mat, control, json, c or python")
    if as_json and out_file == "-":
        raise click_errors.UsageError("--json and --out - would both write to stdout; "
                                      "give --out a file")
    if to == "c" and out_file == "-":
        raise click_errors.UsageError("--to c writes two files (NAME.h, NAME.c); give --out "
                                      "DIR/NAME")

    def run():
        from mrdesign.io.export import export_bytes, export_file

        if out_file == "-":
            data, target = export_bytes(path, to, out_file)
            write_or_print(target, data)
            return
        listed = export_file(path, to, out_file)
        if as_json:
            doc = {"ok": True, "design": str(path), "format": to, "files": listed,
                   **(listed[0] if len(listed) == 1 else {})}
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        elif not quiet:
            for f in listed:
                out.print(f"wrote {escape(f['file'])}")

    guard(run, as_json)

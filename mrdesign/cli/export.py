"""``mrdesign export``: a design for MATLAB, python-control or other tools."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import escape, guard, out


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

    guard(run)

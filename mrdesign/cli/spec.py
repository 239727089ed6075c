"""``mrdesign new`` and ``mrdesign schema``: a template spec to start from; the spec's JSON Schema."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.cli.common import Quiet, err, escape, guard, out, write_or_print


def schema(
    out_file: Annotated[Optional[str], typer.Option(
        "--out", "-o", metavar="PATH", help="Write the schema to this file ('-', the default: "
                                            "stdout).")] = None,
    quiet: Quiet = False,
) -> None:
    """Print the JSON Schema of the spec format (for editors and other tools).

    It is generated from the tables the spec loader uses, so it never disagrees with it on
    keys, types, choices and ranges; cross-field rules (matrix shapes, one channel per row
    of C, the schedule period limit) are checked by the loader only. The committed copy is
    `schema/spec.schema.json`; a spec's first line
    `# yaml-language-server: $schema=PATH` makes VS Code and other editors use it.
    """
    def run():
        from mrdesign.spec.schema import schema_text

        text = schema_text()
        write_or_print("-" if out_file is None else out_file, text.encode("utf-8"))
        if out_file not in (None, "-") and not quiet:
            err.print(f"wrote {escape(str(out_file))}")

    guard(run)


def new(
    path: Annotated[Path, typer.Argument(metavar="PATH", help="The spec file to write (.yaml "
                                         "or .yml).", show_default=False)],
    states: Annotated[int, typer.Option("--states", min=1, help="States n.")] = 3,
    inputs: Annotated[int, typer.Option("--inputs", min=1, help="Inputs m (actuators).")] = 2,
    outputs: Annotated[int, typer.Option("--outputs", min=1, help="Outputs q (sensors).")] = 2,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
    from_mat: Annotated[Optional[Path], typer.Option(
        "--from-mat", help="Make the spec from a MATLAB file's A, B, C (D, Ts optional). Ts = 0, "
                           "or no Ts with --sample-time: a continuous model, discretised at "
                           "--sample-time; Ts > 0: discrete at Ts; neither: discrete, in "
                           "steps.")] = None,
    sample_time: Annotated[Optional[float], typer.Option(
        "--sample-time", min=0.0, help="Seconds per step of the schedule. Without --from-mat: "
                                       "the continuous-time template (domain: continuous, "
                                       "channels in rate_hz and period_s, input_model: hold).")
    ] = None,
    quiet: Quiet = False,
) -> None:
    """Write a commented template spec to start from, or the spec of a MATLAB model.

    The template validates and designs as written (a placeholder plant with one unstable
    mode; the i-th sensor at period 1, 2, 4, 1, ... steps and the j-th actuator at 1, 3, 1,
    ...); replace the plant and the schedule with yours. With --sample-time H it is a
    continuous-time plant sampled every H seconds, its channels in Hz and seconds, its
    actuators holding their value between updates (as a DAC does). With --from-mat FILE.mat
    the plant is the file's A, B, C (a continuous model, Ts = 0 or no Ts with --sample-time,
    is discretised by zero-order hold at --sample-time) and every channel runs every step:
    set their periods. Refuses to overwrite a file unless --force.
    """

    def run():
        from mrdesign.io.template import write_template

        p = write_template(path, states, inputs, outputs, force, from_mat, sample_time)
        if not quiet:
            out.print(f"wrote {escape(str(p))}; next: mrdesign synth {escape(str(p))}")

    guard(run)

"""The ``mrdesign`` command line: parses options, calls one library function, renders.

This package is the only one that imports typer or rich, and the only one that sets exit
codes: 0 success · 1 the design or a check failed · 2 bad input (spec, result file or
options). One module per command group (:mod:`.synth`, :mod:`.check`, :mod:`.batch`,
:mod:`.simulate`, :mod:`.spec`, :mod:`.export`); :mod:`.common` holds what they share.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated, Optional

import typer
import typer.core

from mrdesign import __version__
from mrdesign.cli import batch, check, export, simulate, spec, synth
from mrdesign.cli.common import out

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


def _version(value: bool) -> None:
    if value:
        out.print(f"mrdesign {__version__}")
        raise typer.Exit(0)


@app.callback()
def main(version: Annotated[Optional[bool], typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = None
         ) -> None:
    """mrdesign: multi-rate observer-based controller design."""


class Command(typer.core.TyperCommand):
    """A command whose usage line names its inputs as the README does (``SPEC``, ``DESIGN``),
    without the braces typer puts around a required argument."""

    def collect_usage_pieces(self, ctx):
        return [p[1:-1] if p.startswith("{") and p.endswith("}") else p
                for p in super().collect_usage_pieces(ctx)]


for fn in (synth.synth, check.analyze, batch.batch, check.bound, simulate.simulate,
           spec.schema, spec.new, export.export):
    app.command(cls=Command)(fn)


def run() -> None:
    """The ``mrdesign`` command: :data:`app`, then an immediate exit once stdout and stderr are
    flushed. Every file has been written (atomically) and closed, and every worker pool shut
    down, by the time ``app`` returns; what the immediate exit skips is the interpreter's
    teardown of numpy, scipy, Clarabel and their BLAS thread pools, a noticeable part of a
    short command. Tests and library use call :data:`app` itself."""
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

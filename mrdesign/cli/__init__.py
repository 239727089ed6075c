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
from mrdesign.cli import batch, check, export, rates, simulate, spec, synth
from mrdesign.cli.common import click_errors, err, escape, out

class Group(typer.core.TyperGroup):
    """The command group, with a usage error (a missing argument, an unknown option, a bad
    value) as one line on stderr, ``error: MESSAGE (see 'mrdesign CMD --help')``, exit 2,
    instead of typer's box; the same line style as every other error of the CLI."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
        except click_errors.ClickException as exc:
            if not standalone_mode:
                raise
            ctx = getattr(exc, "ctx", None)
            if type(exc).__name__ == "NoArgsIsHelpError":   # `mrdesign` alone: help, printed
                sys.exit(exc.exit_code)
            where = ctx.command_path if ctx is not None else "mrdesign"
            err.print(f"[bold red]error:[/] {escape(exc.format_message())} "
                      f"(see '{escape(where)} --help')", soft_wrap=True)
            sys.exit(exc.exit_code)
        except typer.Abort:
            if not standalone_mode:
                raise
            err.print("[bold red]aborted[/]")
            sys.exit(1)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(
    name="mrdesign",
    cls=Group,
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


for fn in (synth.synth, check.analyze, batch.batch, check.bound, rates.rates,
           simulate.simulate, spec.schema, spec.new, export.export):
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

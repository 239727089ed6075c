"""What every command shares: the consoles (stdout for results, stderr for progress and
errors), the guard that turns library errors into one red line and an exit code, the progress
bar, and small table helpers. rich is imported on first use."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from mrdesign.errors import MrDesignError

#: click's exceptions as typer raises them (typer carries its own copy of click in recent
#: versions): UsageError, ClickException, ...
click_errors = sys.modules[typer.BadParameter.__module__]

# The options every command shares, defined once so that they mean the same everywhere
# (README "Command-line conventions"): the input file is positional; --json prints JSON on
# stdout; --out/-o names what is written (a prefix where several files are written, a path
# where one is, and there '-' means stdout); --quiet/-q prints nothing but errors.

#: ``--quiet, -q`` of every command
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors; the "
                                     "exit code tells the outcome.")]

#: ``--json`` of every command that reports a result
Json = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout "
                                    "instead of the summary.")]

#: ``--executor`` of batch and rates (mrdesign.cluster)
Executor = Annotated[str, typer.Option("--executor", help="local (worker processes on this "
                                       "machine) or dask (an existing Dask cluster, see "
                                       "--scheduler).",
                                       autocompletion=lambda: ["local", "dask"])]


def scheduler_option(needs: str) -> typer.models.OptionInfo:
    """``--scheduler ADDRESS`` of batch and rates; ``needs`` says what the workers need."""
    return typer.Option("--scheduler", help="Address of the Dask scheduler for --executor "
                        f"dask, e.g. tcp://10.0.0.5:8786. Its workers need {needs}.")


#: the positional DESIGN of analyze, simulate and export
Design = Annotated[Optional[Path], typer.Argument(
    metavar="DESIGN", show_default=False,
    help="A design NPZ (from synth) or a controller NPZ (from bound --out).")]

#: ``--gains, -g``: an alias of DESIGN
Gains = Annotated[Optional[Path], typer.Option("--gains", "-g", metavar="DESIGN",
                                               show_default=False,
                                               help="The same as the positional DESIGN.")]


def design_path(design: Path | None, gains: Path | None) -> Path:
    """The design file from the positional DESIGN or its alias --gains (exactly one)."""
    if design is not None and gains is not None and design != gains:
        raise typer.BadParameter("give the design once: DESIGN or --gains, not both")
    path = design if design is not None else gains
    if path is None:
        raise click_errors.UsageError("missing DESIGN, the design NPZ (or --gains DESIGN)")
    return path


def write_or_print(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, or to stdout when ``path`` is '-'."""
    if str(path) == "-":
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return
    from mrdesign.io.results import write_atomic

    write_atomic({Path(path): data})


class Console:
    """A rich Console made on first use: a quiet run that succeeds prints nothing and need
    not import rich at all."""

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
    """rich.markup.escape, imported on first use (:class:`Console`)."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def Table(*args, **kwargs):  # noqa: N802 - stands for rich.table.Table
    """A rich Table, imported on first use (:class:`Console`)."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


out = Console(highlight=False)


err = Console(stderr=True, highlight=False)


def fail(exc: MrDesignError, as_json: bool = False) -> None:
    """The error's lines on stderr and its exit code; with ``as_json`` also a JSON document on
    stdout (``{"ok": false, "error": {"type", "exit_code", "messages"}}``), so that a script
    reading --json output gets one on failure too."""
    for line in exc.lines():
        if line.startswith("hint: "):
            err.print(f"[bold yellow]hint:[/] {escape(line[6:])}", soft_wrap=True)
        else:
            err.print(f"[bold red]error:[/] {escape(line)}", soft_wrap=True)
    if as_json:
        doc = {"ok": False, "error": {"type": type(exc).__name__, "exit_code": exc.exit_code,
                                      "messages": exc.lines()}}
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
    raise typer.Exit(exc.exit_code)


def guard(fn, as_json: bool = False):
    """Run fn(); library errors become red lines and their exit code, never a traceback
    (and, with ``as_json``, a JSON error document on stdout: :func:`fail`)."""
    try:
        return fn()
    except MrDesignError as exc:
        fail(exc, as_json)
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


class ProgressBar:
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

    def count(self, i: int, total: int) -> None:
        """Progress without a γ (a count of solves)."""
        if self.progress:
            self.progress.update(self.task, completed=i, total=total, gamma="—")

    def phase(self, text: str) -> None:
        """The label in front of the bar, for the steps after the iterations."""
        if self.progress:
            self.progress.update(self.task, description=text)


def num(x, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def seconds(steps: int, sample_time: float | None) -> str:
    """``steps`` as a time: "(0.05 s)" with a sample time, "" for a plant in steps."""
    return "" if sample_time is None else f" ({steps * sample_time:.4g} s)"


def kv_table(title: str) -> Table:
    """A two-column (name, value) summary table."""
    t = Table(title=title, show_header=False, title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    return t

"""Exceptions of mrdesign.

Every error the library raises on purpose is a :class:`MrDesignError`; the CLI turns it into
one line per problem and an exit code (``exit_code``), never a traceback.
"""

from __future__ import annotations


class MrDesignError(Exception):
    """Base class of every error mrdesign raises on purpose."""

    exit_code = 1

    def lines(self) -> list[str]:
        """The message as the lines the CLI prints."""
        return [str(self)]


class SpecError(MrDesignError, ValueError):
    """A spec that cannot be designed: every problem found, each naming its path."""

    exit_code = 2

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__(prefix + "; ".join(self.problems))

    def lines(self) -> list[str]:
        prefix = f"{self.source}: " if self.source else ""
        return [prefix + p for p in self.problems]

    def __reduce__(self):
        return (type(self), (self.problems, self.source))


class ResultFileError(MrDesignError, ValueError):
    """An unreadable, truncated or inconsistent result file (NPZ)."""

    exit_code = 2


class OutputError(MrDesignError, OSError):
    """An output that cannot be written (a read-only or missing place, ``-`` where files are
    named): found before any work where the command knows its outputs (exit 2)."""

    exit_code = 2


class SolverError(MrDesignError, RuntimeError):
    """An SDP whose solver status is not a usable optimum (infeasible, inaccurate, failed)."""

    exit_code = 1

    def __init__(self, what: str, status: str, detail: str = "", hint: str = ""):
        self.what = what
        self.status = status
        self.detail = detail
        self.hint = hint
        msg = f"{what}: solver status {status}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)

    def lines(self) -> list[str]:
        """The message, then the hint (what in the spec may cause it) when there is one."""
        return [str(self)] + ([f"hint: {self.hint}"] if self.hint else [])

    def __reduce__(self):            # picklable, so that worker processes can return it
        return (type(self), (self.what, self.status, self.detail, self.hint))


class DesignError(MrDesignError, RuntimeError):
    """A design that finished but did not meet its own checks (unstable, failed verification)."""

    exit_code = 1

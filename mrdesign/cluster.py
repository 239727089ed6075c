"""Where the tasks of ``batch`` and ``rates`` run: worker processes on this machine
(``local``) or an existing Dask cluster (``dask``, dask.distributed, the ``dask`` extra)."""

from __future__ import annotations

from mrdesign.errors import MrDesignError
from mrdesign.settings import DEFAULTS, Settings

EXECUTORS = ("local", "dask")


class ExecutorError(MrDesignError):
    """Bad executor options, or no scheduler at the address (exit 2)."""

    exit_code = 2


def check_executor(executor: str, scheduler: str | None) -> None:
    """ExecutorError unless ``executor`` is known and ``scheduler`` goes with it."""
    if executor not in EXECUTORS:
        raise ExecutorError(f"--executor: expected one of {', '.join(EXECUTORS)}, got "
                            f"{executor!r}")
    if executor == "dask" and not scheduler:
        raise ExecutorError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if executor == "local" and scheduler:
        raise ExecutorError("--scheduler goes with --executor dask")


def dask_client(scheduler: str, settings: Settings = DEFAULTS):
    """A dask.distributed Client of the scheduler at ``scheduler``; ExecutorError in one line
    when distributed is missing or the scheduler cannot be reached within
    ``settings.numerics.dask_connect_timeout``."""
    try:
        from distributed import Client
    except ImportError:
        raise ExecutorError("--executor dask needs dask.distributed: "
                            "pip install 'mrdesign[dask]'") from None
    try:
        return Client(scheduler, timeout=settings.numerics.dask_connect_timeout,
                      set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ExecutorError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler "
                            f"({type(exc).__name__}: {exc})") from None

"""The sampling-rate study as the API gives it (``mrdesign rates``): the bounds of every
combination (:mod:`mrdesign.rates`), the designs of the front's cheapest schedules, and the
study's files."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from mrdesign.api import PathLike, synthesize_with_bound
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.spec import Spec, load_spec


def rate_study(spec: Spec | PathLike, *, jobs: int = 1, design: int = 0, progress=None,
               executor: str = "local", scheduler: str | None = None,
               settings: Settings = DEFAULTS):
    """The sampling-rate study of a spec's ``rates:`` block (``mrdesign rates``).

    Parameters
    ----------
    spec : Spec or path
        A spec with ``rates:`` (loaded from its text: each row's spec is written from it).
    jobs : int
        Worker processes for the bounds (``executor="local"``).
    design : int
        Also design (``synth`` with the bound, at least two starts: one from the bound's
        controller) the ``design`` cheapest schedules of the Pareto front; their row's
        ``design``: certified γ, verified, status, γ/γ*.
    progress : callable, optional
        ``progress(done, total)`` after each bound.
    executor, scheduler : str
        ``"local"`` (processes here) or ``"dask"`` with the scheduler's address: the bounds
        are tasks of plain data (a row's spec, the settings), so the workers need no files.

    Returns
    -------
    RateStudy
        ``rows`` (one per combination: ``rates``, ``periods``, ``offsets``, ``M``, ``cost``,
        ``gamma_star`` or None, ``status``, ``on_front``), ``front``, ``base_period``.
    """
    import dataclasses

    from mrdesign.rates import rate_study as _study
    from mrdesign.spec import spec_from_text

    spec = spec if isinstance(spec, Spec) else load_spec(spec)
    study = _study(spec, jobs=jobs, progress=progress, executor=executor,
                   scheduler=scheduler, settings=settings)
    for row in study.front[:design]:             # at least two starts: one from the bound's
        s = spec_from_text(study.row_spec_text(row))
        s = dataclasses.replace(s, design=dataclasses.replace(
            s.design, starts=max(2, s.design.starts)))
        r, _ = synthesize_with_bound(s, settings=settings)
        row["design"] = {"gamma": r.gamma, "verified": r.ok, "status": r.status,
                         "gap": r.gamma / row["gamma_star"]}
    return study


def rates_file(spec_path: str | Path, out_prefix: str | Path | None = None, *, jobs: int = 1,
               design: int = 0, executor: str = "local", scheduler: str | None = None,
               write_specs: str | Path | None = None,
               announce: Callable[[int, list[str]], None] | None = None, progress=None,
               settings: Settings = DEFAULTS) -> dict:
    """The study of a spec file (:func:`rate_study`) written as PREFIX.json, PREFIX.csv and,
    with matplotlib, PREFIX.png (default prefix: the spec's path without its suffix plus
    ``-rates``); with ``write_specs``, the spec of every front schedule into that folder.
    ``announce(combinations, channels)`` before the first bound. Returns the study's document
    with ``files``. Nothing is written when the study fails."""
    from mrdesign.io.plots import PlotError, require_matplotlib
    from mrdesign.io.results import output_prefix, write_atomic
    from mrdesign.io.study import write_study
    from mrdesign.rates import combinations, require_rates

    prefix = output_prefix(out_prefix, str(Path(spec_path).with_suffix("")) + "-rates")
    s = load_spec(spec_path)
    require_rates(s)
    if announce is not None:
        announce(len(combinations(s)), list(s.rates.candidates))
    study = rate_study(s, jobs=jobs, design=design, executor=executor, scheduler=scheduler,
                       progress=progress, settings=settings)
    try:                                     # the figure needs the plot extra, the data not
        require_matplotlib()
        figure = True
    except PlotError:
        figure = False
    files = write_study(study, prefix, figure)
    if write_specs is not None:
        write_atomic({Path(write_specs) / f"{s.name}-rates-{r['index']}.yaml":
                      study.row_spec_text(r).encode() for r in study.front})
    return {**study.to_dict(), "files": [str(f) for f in files]}

"""The Python API: ``from mrdesign import load_spec, synthesize, analyze, simulate``, and the
whole operations on files that the ``mrdesign`` commands call (one function per command; the
CLI only renders).

Each function takes objects or file paths and returns a result object; none prints or exits.
Errors are :class:`~mrdesign.errors.MrDesignError` subclasses (``SpecError`` for bad input,
``SolverError`` when an SDP fails, ``ResultFileError`` for a bad NPZ).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

from mrdesign.checks.verify import AnalysisReport, analyze_controller, analyze_design
from mrdesign.linalg.blas import shared_threads, single_blas_thread
from mrdesign.errors import SpecError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.io.results import LoadedDesign, load_design
from mrdesign.spec import Spec, load_spec
from mrdesign.spec.frommodel import spec_from_statespace  # noqa: F401 - part of the API

if TYPE_CHECKING:                       # imported lazily: `import mrdesign` stays light
    from mrdesign.design.result import DesignResult
    from mrdesign.simulation import Trace

PathLike = Union[str, Path]


def _spec(spec: Spec | PathLike) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def synthesize(spec: Spec | PathLike, *, iterations: int | None = None,
               progress: Callable[[int, int, float], None] | None = None,
               save: PathLike | None = None, workers: int | str = 1,
               phase: Callable[[str], None] | None = None,
               settings: Settings = DEFAULTS) -> "DesignResult":
    """Design periodic observer-based gains by Algorithm 1 and verify them.

    Parameters
    ----------
    spec : Spec or path
        A validated spec (:func:`load_spec`) or the path of a YAML spec.
    iterations : int, optional
        Iterations of Algorithm 1; default: the spec's ``design.iterations``.
    progress : callable, optional
        Called as ``progress(i, i_max, gamma_i)`` after each iteration.
    phase : callable, optional
        Called as ``phase(text)`` when the verification of the final gains starts
        (``"verifying"``; ``"verifying iteration j"`` when it steps back to iteration j).
    save : path, optional
        Also write ``SAVE.npz`` and ``SAVE.json`` (the files of ``mrdesign synth --out SAVE``,
        without the optimality bound).
    workers : int or "auto"
        Processes solving Problem 1's independent blocks: 1 (default) here, or ``"auto"``
        (the CPUs when M·N_d >= 100, what ``mrdesign synth`` uses). The result does not
        depend on it. Workers are spawned: in a script, guard the entry point with
        ``if __name__ == "__main__":``.
    settings : Settings, optional
        Every tolerance and heuristic (:class:`mrdesign.settings.Settings`); default
        :data:`mrdesign.settings.DEFAULTS`.

    Returns
    -------
    DesignResult
        ``gamma`` (the certified γ), ``gamma_history`` (exact norms of the iterates), ``F``
        (M, m, N_d) and ``L`` (M, N_d, q), ``status`` and ``stop_reason``, ``verification``
        (lifted norm, certificate, stability; ``ok`` when all pass), ``plant``, ``E1k``,
        ``E2k``, ``timings``.

    Raises
    ------
    SpecError
        The spec is invalid or the schedule hides an unstable mode.
    SolverError
        The initial gains or the first analysis could not be computed.
    """
    from mrdesign.design.algorithm import synthesize as _synthesize

    result = _synthesize(_spec(spec), progress=progress, iterations=iterations, workers=workers,
                         phase=phase, settings=settings)
    if save is not None:
        from mrdesign.io.results import write_design

        write_design(result, save, None)
    return result


def _loaded(design) -> "LoadedDesign":
    from mrdesign.io.results import LoadedDesign, load_design

    if isinstance(design, LoadedDesign):
        return design
    if isinstance(design, (str, Path)):
        return load_design(design)
    return LoadedDesign(path="", F=design.F, L=design.L, plant=design.plant, E1k=design.E1k,
                        E2k=design.E2k, gamma=design.gamma,
                        gamma_history=np.asarray(design.gamma_history),
                        spec_yaml=design.spec.source_text)


def analyze(design: "DesignResult | LoadedDesign | PathLike", *,
            spec: Spec | PathLike | None = None, rtol: float | None = None,
            settings: Settings = DEFAULTS) -> "AnalysisReport":
    """Verify a design independently of how it was made (what ``mrdesign analyze`` does).

    Parameters
    ----------
    design : DesignResult, LoadedDesign or path
        The result of :func:`synthesize`, or a design/controller NPZ file.
    spec : Spec or path, optional
        Evaluate the gains on this spec's plant and schedule instead of the design's own
        (same M and dimensions), e.g. a perturbed plant.
    rtol : float
        Largest accepted relative difference between the certified γ and the lifted norm.
    settings : Settings, optional
        Every tolerance and heuristic; default :data:`mrdesign.settings.DEFAULTS`.

    Returns
    -------
    AnalysisReport
        ``ok`` and ``problems``; ``stability`` (monodromy spectral radii), ``gamma_lmi``
        (analysis LMI optimum), ``lifted_hinf_norm`` (AB13DD), ``certificate`` (an LMI
        solution checked by numpy eigenvalues; its ``gamma`` is the certified γ).
    """
    from mrdesign.checks.verify import analyze_controller, analyze_design
    from mrdesign.plant.periodic import plant_from_spec

    d = _loaded(design)
    plant, E1k, E2k = d.plant, d.E1k, d.E2k
    if spec is not None:
        s = _spec(spec)
        plant, _, E1k, E2k = plant_from_spec(s)
        if (plant.M, plant.N_d, plant.m, plant.q) != (d.plant.M, d.plant.N_d, d.plant.m,
                                                      d.plant.q):
            from mrdesign.errors import SpecError
            raise SpecError(["M, N_d, m or q differ from the design's"], s.path)
    if d.controller is not None:
        return analyze_controller(plant, d.controller, E1k, E2k, rtol=rtol, settings=settings)
    return analyze_design(plant, d.F, d.L, E1k, E2k, rtol=rtol, settings=settings)


def simulate(design: "DesignResult | LoadedDesign | PathLike", *, steps: int | None = None,
             seed: int | None = None, x0=None, xhat0=None) -> "Trace":
    """Simulate the multi-rate loop step by step with random noise (``mrdesign simulate``).

    Parameters
    ----------
    design : DesignResult, LoadedDesign or path
        An observer-based design, or a controller file from ``mrdesign bound``; the spec
        stored with it gives the plant and the ``simulation`` defaults.
    steps, seed : int, optional
        Horizon and noise seed; default: the spec's ``simulation`` block.
    x0, xhat0 : array_like, optional
        Initial plant state (n) and observer state (n or N_d); default: the spec's. A
        general controller starts at x_c = 0.

    Returns
    -------
    Trace
        Arrays ``k, x, xhat, e, xc, u, y, dv, dw, z`` (row k is time k; ``y`` is NaN where a
        sensor is not read; ``xhat``/``e`` belong to an observer, ``xc`` to a general
        controller, the others have no columns) and ``gsim`` = ‖z‖₂/‖d‖₂.
    """
    from mrdesign.simulation import simulate as _simulate
    from mrdesign.spec import spec_from_text

    d = _loaded(design)
    s = design.spec if hasattr(design, "spec") else spec_from_text(d.spec_yaml)
    return _simulate(s, d, steps=steps, seed=seed, x0=x0, xhat0=xhat0)


def _names(spec_yaml: str):
    """Channel names from a stored spec, or None when it does not validate."""
    from mrdesign.spec import spec_from_text

    try:
        s = spec_from_text(spec_yaml)
    except Exception:  # noqa: BLE001 - names are cosmetic; a bad stored spec must not stop us
        return None, None
    return [c.name for c in s.sensors], [c.name for c in s.actuators]


@single_blas_thread
def analyze_file(gains: str | Path, spec: str | Path | None = None,
                 rtol: float | None = None,
                 settings: Settings = DEFAULTS) -> tuple[LoadedDesign, AnalysisReport, str]:
    """Read a design NPZ and check it, on its own plant or on the plant and schedule of
    another spec (same M and dimensions). A spec with ``models:`` (the stored one, or
    ``spec``) checks every model: the report is then a
    :class:`mrdesign.checks.family.FamilyReport`. Returns the design, the report and what
    was used."""
    from mrdesign.plant.periodic import plant_from_spec

    d = load_design(gains)
    sensors, actuators = _names(d.spec_yaml)
    plant, E1k, E2k, used = d.plant, d.E1k, d.E2k, "the plant stored in the NPZ"
    family = _stored_family(d.spec_yaml)
    if spec is not None:
        from mrdesign.spec import load_spec

        s = load_spec(spec)
        plant, sched, E1k, E2k = plant_from_spec(s)
        _same_shape(d, plant, E1k, gains, spec)
        sensors, actuators = list(sched.sensor_names), list(sched.actuator_names)
        used = f"the plant and schedule of {spec}"
        family = s if s.models else None
    if family is None:
        return d, _analyze_on(d, plant, E1k, E2k, sensors, actuators, rtol, settings), used
    from mrdesign.checks.family import FamilyReport

    reports = []
    for name in family.model_names:
        plant_m, _, E1k_m, E2k_m = plant_from_spec(family.model(name))
        reports.append((name, _analyze_on(d, plant_m, E1k_m, E2k_m, sensors, actuators, rtol,
                                          settings)))
    where = "the stored spec" if spec is None else str(spec)
    return d, FamilyReport(reports), f"the {len(reports)} models of {where}"


def _stored_family(spec_yaml: str):
    """The stored spec when it validates and has ``models:``, else None."""
    from mrdesign.spec import spec_from_text

    try:
        s = spec_from_text(spec_yaml)
    except Exception:  # noqa: BLE001 - a bad stored spec: the stored plant alone is checked
        return None
    return s if s.models else None


def _same_shape(d: LoadedDesign, plant, E1k, gains, spec) -> None:
    """SpecError unless the spec's plant has the dimensions of the design's."""
    mine = {"M": d.plant.M, "N_d": d.plant.N_d, "m": d.plant.m, "q": d.plant.q,
            "disturbances m2+q2": d.plant.n_d, "evaluated outputs p": d.E1k.shape[1]}
    theirs = {"M": plant.M, "N_d": plant.N_d, "m": plant.m, "q": plant.q,
              "disturbances m2+q2": plant.n_d, "evaluated outputs p": E1k.shape[1]}
    diff = [f"{k} = {theirs[k]} (the gains have {mine[k]})" for k in mine
            if mine[k] != theirs[k]]
    if diff:
        raise SpecError([f"does not match the gains in {gains}: " + "; ".join(diff)],
                        str(spec))


def _analyze_on(d: LoadedDesign, plant, E1k, E2k, sensors, actuators, rtol, settings):
    """The design's controller checked on this plant."""
    if d.controller is not None:
        return analyze_controller(plant, d.controller, E1k, E2k, sensors, actuators,
                                  rtol=rtol, settings=settings)
    return analyze_design(plant, d.F, d.L, E1k, E2k, sensors, actuators, rtol=rtol,
                          settings=settings)


@single_blas_thread
def bound_file(spec_path: str | Path, direct: bool = False, out: str | Path | None = None,
               settings: Settings = DEFAULTS):
    """The optimality bound of a spec (docs/method.md §10): (summary dict, BoundResult or None, files).
    With ``out``, the recovered controller is written as OUT.npz / OUT.json."""
    from mrdesign.design.bound import bound_summary
    from mrdesign.io.results import output_prefix, write_controller
    from mrdesign.plant.periodic import plant_from_spec
    from mrdesign.spec import load_spec

    s = load_spec(spec_path)
    if out is not None:
        out = output_prefix(out, Path(spec_path).stem)             # checked before the SDP
    plant, _, E1k, E2k = plant_from_spec(s)
    doc, r = bound_summary(plant, E1k, E2k, direct=direct, settings=settings)
    doc = {"spec": {"name": s.name, "path": s.path, "sha256": s.sha256}, **doc}
    files = ()
    if out is not None and r is not None:
        files = write_controller(r.controller, plant, E1k, E2k, r.gamma, s.source_text, out,
                                 doc)
    return doc, r, files


@single_blas_thread
def simulate_file(gains: str | Path, steps: int | None = None, seed: int | None = None,
                  zero_initial: bool = False, model: str | None = None):
    """Simulate the loop of a design NPZ with the spec stored in it (its ``simulation`` block
    gives the defaults). For a family (``models:``) the physical plant is the model named
    ``model`` (default: the nominal one); the controller is the same. Returns (design, the
    spec of the plant simulated, trace)."""
    d, stored = _stored_spec(gains)
    if model is not None and model not in stored.model_names:
        raise SpecError([f"--model {model}: the stored spec's models are "
                         + ", ".join(stored.model_names)], str(gains))
    spec = stored.model(model) if stored.models and model is not None else stored
    return d, spec, _simulate_on(d, spec, steps, seed, zero_initial)


def simulate_files(gains: str | Path, out_prefix: str | Path | None = None, *,
                   steps: int | None = None, seed: int | None = None,
                   zero_initial: bool = False, model: str | None = None, csv: bool = False,
                   plot: str | Path | None = None):
    """``mrdesign simulate``: :func:`simulate_file`, the plant between the samples for a
    continuous one (``simulation.substeps``), every model's Gsim for a family (same noise),
    the trace written as PREFIX.npz or .csv and PREFIX.json (default prefix: the NPZ's path
    without its suffix plus ``-trace``), and with ``plot`` the figures into that folder
    (checked before anything is written). Returns (design, spec, trace document, figures)."""
    from mrdesign.io.results import output_prefix, write_trace
    from mrdesign.simulation import between_samples

    prefix = output_prefix(out_prefix, str(Path(gains).with_suffix("")) + "-trace")
    if plot is not None:
        from mrdesign.io.plots import plot_folder
        plot_folder(plot)  # fail before writing anything
    d, spec, trace = simulate_file(gains, steps, seed, zero_initial, model)
    family = simulate_family(gains, steps, seed, zero_initial)
    fine = (between_samples(spec, d, trace, spec.simulation.substeps)
            if spec.simulation.substeps > 1 and d.controller is None else None)
    extra = {"gains": str(gains), "gamma": d.gamma, "zero_initial": zero_initial}
    if family:
        extra.update(model=model or "nominal",
                     models={name: tr.gsim for name, tr in family.items()})
    _, _, doc = write_trace(trace, prefix, spec, csv, extra, None if csv else fine)
    figures = [str(f) for f in plot_design(d, spec, trace, plot, fine)] if plot else []
    if plot and family:
        from mrdesign.io.plots import plot_models

        figures.append(str(plot_models(family, spec.n, Path(plot) / "models.png",
                                       spec.sample_time, spec.state_labels)))
    return d, spec, doc, figures


@single_blas_thread
def simulate_family(gains: str | Path, steps: int | None = None, seed: int | None = None,
                    zero_initial: bool = False) -> dict:
    """Every model's trace of a family design, with the same noise: {name: trace}; {} for a
    design of one plant."""
    d, stored = _stored_spec(gains)
    return {name: _simulate_on(d, stored.model(name), steps, seed, zero_initial)
            for name in (stored.model_names if stored.models else [])}


def _stored_spec(gains):
    """(the loaded design, its stored spec), checked to fit each other."""
    from mrdesign.spec import spec_from_text

    d = load_design(gains)
    try:
        spec = spec_from_text(d.spec_yaml, path=f"{gains}:spec_yaml")
    except SpecError as exc:
        raise SpecError(["the spec stored in the NPZ does not validate: " + exc.problems[0]],
                        str(gains)) from None
    if spec.N_d != d.plant.N_d:
        raise SpecError([f"the stored spec has N_d = {spec.N_d}, the gains {d.plant.N_d}"],
                        str(gains))
    return d, spec


def _simulate_on(d, spec, steps, seed, zero_initial: bool):
    import numpy as np

    from mrdesign.simulation import simulate

    zeros = (np.zeros(spec.n), np.zeros(d.plant.N_d)) if zero_initial else (None, None)
    return simulate(spec, d, steps=steps, seed=seed, x0=zeros[0], xhat0=zeros[1])


def plot_design(d: LoadedDesign, spec, trace, directory: str | Path, fine=None) -> list[Path]:
    """The figures of a design and its simulation into ``directory``: the γ history (not for
    a bound controller), the states (between the samples too with ``fine``, an
    :class:`mrdesign.simulation.Intersample`), the estimation errors, the inputs and
    readings, the schedule."""
    from mrdesign.io import plots

    out = Path(directory)
    files = []
    if d.controller is None:           # a bound controller has no iterations to draw
        files.append(plots.plot_gamma_history(d.gamma_history, out / "gamma_history.png",
                                              f"{spec.name}: γ by iteration"))
    if trace is not None:
        labels = spec.state_labels
        files.append(plots.plot_states(trace, spec.n, out / "states.png", spec.sample_time,
                                       labels, fine))
        if trace.e.shape[1]:       # a general controller has no estimate
            files.append(plots.plot_errors(trace, spec.n, out / "errors.png",
                                           spec.sample_time, labels))
        files.append(plots.plot_signals(trace, [c.name for c in spec.sensors],
                                        [c.name for c in spec.actuators], out / "signals.png",
                                        spec.sample_time, d.plant.T))
    files.append(plots.plot_schedule(d.plant.S, d.plant.T, [c.name for c in spec.sensors],
                                     [c.name for c in spec.actuators], out / "schedule.png",
                                     spec.sample_time))
    return files


def _start_bound(spec, settings: Settings = DEFAULTS):
    """(executor, future of the bound document without its gap, gains) for this spec's
    plant; ``gains()`` waits for the bound and returns the observer-based readings of its
    controller (:func:`mrdesign.design.bound.observer_starts`, perhaps none): start 1's
    candidate initial gains when ``design.starts`` > 1 (none are computed otherwise)."""
    from concurrent.futures import ThreadPoolExecutor

    from mrdesign.design.bound import bound_summary, family_bound_summary, observer_starts
    from mrdesign.plant.periodic import plant_from_spec

    plant, _, E1k, E2k = plant_from_spec(spec)
    box: dict = {}

    wanted = spec.design.starts > 1 and settings.starts.bound_start

    def solve():
        if spec.models:                 # a family: the largest model's γ*, no start from it
            return family_bound_summary(spec, settings)
        doc, r = bound_summary(plant, E1k, E2k, settings=settings)
        box["gains"] = [] if r is None or not wanted else observer_starts(plant, r, settings)
        return doc

    pool = ThreadPoolExecutor(1, thread_name_prefix="mrdesign-bound")
    future = pool.submit(solve)

    def gains():
        try:
            future.result()
        except Exception:               # noqa: BLE001 - no bound, no start from it
            return []
        return box.get("gains", [])

    return pool, future, gains


def _known(future) -> float | None:
    """γ* of a bound computation once it is done and reliable, else None."""
    if not future.done() or future.cancelled() or future.exception() is not None:
        return None
    g = future.result().get("gamma_bound")
    return float(g) if g is not None and g > 0 else None


def synthesize_with_bound(spec: Spec | PathLike, *, iterations: int | None = None,
                          progress=None, workers: int | str = "auto", phase=None,
                          settings: Settings = DEFAULTS):
    """Algorithm 1 with the optimality bound computed beside it, as ``mrdesign synth`` runs
    them: (result, the bound's document with the gap γ/γ*). The document is None when the
    run was interrupted (Ctrl-C, status ``interrupted``): the bound is then abandoned.
    ``progress``, ``phase`` and ``workers`` as in :func:`synthesize`; ``phase("optimality
    bound")`` too when the design is done before the bound.

    The bound depends on the plant only, so it is computed in a second thread while
    Algorithm 1 runs: its SDP solve (Clarabel releases the GIL) overlaps the design; its
    assembly in Python does not (on the paper the design takes about the same time with and
    without the bound). The design then shares the cores with it
    (:func:`mrdesign.linalg.blas.shared_threads`: the analysis' two chains in turn). With
    ``design.starts`` > 1, start 1 starts from its controller once it is there (instead of
    solving the same SDP again)."""
    from mrdesign.design.algorithm import synthesize as _synthesize
    from mrdesign.design.bound import with_gap

    s = _spec(spec)
    pool, future, gains = _start_bound(s, settings)
    try:
        result = _synthesize(s, progress=progress, iterations=iterations, workers=workers,
                             phase=phase, bound=lambda: _known(future), bound_gains=gains,
                             settings=shared_threads(settings, 2))
        if result.status == "interrupted":
            return result, None
        if phase and not future.done():
            phase("optimality bound")
        return result, with_gap(future.result(), result.gamma)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


@single_blas_thread
def synth_file(spec_path: str | Path, out_prefix: str | Path | None = None,
               iterations: int | None = None, with_bound: bool = True,
               plot_dir: str | Path | None = None, progress=None, workers: int | None = None,
               phase=None, settings: Settings = DEFAULTS):
    """Validate a spec, run Algorithm 1 with the bound beside it
    (:func:`synthesize_with_bound`; without it when ``with_bound`` is false), write
    PREFIX.npz / PREFIX.json (and the γ history figure into ``plot_dir``). Returns (spec,
    result, JSON document). Nothing is written when anything before the write fails. A run
    ended by Ctrl-C (status ``interrupted``) is written as PREFIX.interrupted.npz / .json,
    without the bound. ``progress`` and ``phase`` as in :func:`synthesize`."""
    from mrdesign.design.algorithm import synthesize as _synthesize
    from mrdesign.io.results import output_paths, output_prefix, write_design

    s = load_spec(spec_path)
    prefix = output_prefix(out_prefix, Path(spec_path).stem)      # checked before any work
    if plot_dir is not None:
        from mrdesign.io.plots import plot_folder
        plot_folder(plot_dir)
    workers = "auto" if workers is None else workers
    bound_doc = None
    if with_bound:
        result, bound_doc = synthesize_with_bound(s, iterations=iterations, progress=progress,
                                                  workers=workers, phase=phase,
                                                  settings=settings)
    else:
        result = _synthesize(s, progress=progress, iterations=iterations, workers=workers,
                             phase=phase, settings=settings)
    if result.status == "interrupted":
        # the run was cut short: its best iterate goes beside, never over, a complete design
        stem = output_paths(prefix)[0].with_suffix("")
        prefix = stem.with_name(stem.name + ".interrupted")
    _, _, doc = write_design(result, prefix, bound_doc)
    if plot_dir is not None:
        from mrdesign.io.plots import plot_gamma_history
        path = plot_gamma_history(result.gamma_history, Path(plot_dir) / "gamma_history.png",
                                  f"{s.name}: γ by iteration")
        doc["files"]["gamma_history_png"] = str(path)
    return s, result, doc

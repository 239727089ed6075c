"""Whole operations on files, one function per CLI command (the CLI only renders)."""

from __future__ import annotations

from pathlib import Path

from .analysis import AnalysisReport, analyze_controller, analyze_design
from .blas import single_blas_thread
from .errors import SpecError
from .results import LoadedDesign, load_design


def _names(spec_yaml: str):
    """Channel names from a stored spec, or None when it does not validate."""
    from .spec import spec_from_text

    try:
        s = spec_from_text(spec_yaml)
    except Exception:  # noqa: BLE001 - names are cosmetic; a bad stored spec must not stop us
        return None, None
    return [c.name for c in s.sensors], [c.name for c in s.actuators]


@single_blas_thread
def analyze_file(gains: str | Path, spec: str | Path | None = None,
                 rtol: float = 1e-4) -> tuple[LoadedDesign, AnalysisReport, str]:
    """Read a design NPZ and check it, on its own plant or on the plant and schedule of
    another spec (same M and dimensions). Returns the design, the report and what was used."""
    d = load_design(gains)
    sensors, actuators = _names(d.spec_yaml)
    plant, E1k, E2k, used = d.plant, d.E1k, d.E2k, "the plant stored in the NPZ"
    if spec is not None:
        from .periodic import plant_from_spec
        from .spec import load_spec

        s = load_spec(spec)
        plant, sched, E1k, E2k = plant_from_spec(s)
        mine = {"M": d.plant.M, "N_d": d.plant.N_d, "m": d.plant.m, "q": d.plant.q,
                "disturbances m2+q2": d.plant.n_d, "evaluated outputs p": d.E1k.shape[1]}
        theirs = {"M": plant.M, "N_d": plant.N_d, "m": plant.m, "q": plant.q,
                  "disturbances m2+q2": plant.n_d, "evaluated outputs p": E1k.shape[1]}
        diff = [f"{k} = {theirs[k]} (the gains have {mine[k]})" for k in mine
                if mine[k] != theirs[k]]
        if diff:
            raise SpecError([f"does not match the gains in {gains}: " + "; ".join(diff)],
                            str(spec))
        sensors, actuators = list(sched.sensor_names), list(sched.actuator_names)
        used = f"the plant and schedule of {spec}"
    if d.controller is not None:
        report = analyze_controller(plant, d.controller, E1k, E2k, sensors, actuators,
                                    rtol=rtol)
    else:
        report = analyze_design(plant, d.F, d.L, E1k, E2k, sensors, actuators, rtol=rtol)
    return d, report, used


@single_blas_thread
def bound_file(spec_path: str | Path, direct: bool = False, out: str | Path | None = None):
    """The optimality bound of a spec (METHOD §10): (summary dict, BoundResult or None, files).
    With ``out``, the recovered controller is written as OUT.npz / OUT.json."""
    from .bound import bound_summary
    from .periodic import plant_from_spec
    from .results import write_controller
    from .spec import load_spec

    s = load_spec(spec_path)
    plant, _, E1k, E2k = plant_from_spec(s)
    doc, r = bound_summary(plant, E1k, E2k, direct=direct)
    doc = {"spec": {"name": s.name, "path": s.path, "sha256": s.sha256}, **doc}
    files = ()
    if out is not None and r is not None:
        files = write_controller(r.controller, plant, E1k, E2k, r.gamma, s.source_text, out,
                                 doc)
    return doc, r, files


@single_blas_thread
def simulate_file(gains: str | Path, steps: int | None = None, seed: int | None = None,
                  zero_initial: bool = False):
    """Simulate the loop of a design NPZ with the spec stored in it (its ``simulation`` block
    gives the defaults). Returns (design, spec, trace)."""
    import numpy as np

    from .simulation import simulate
    from .spec import spec_from_text

    d = load_design(gains)
    try:
        spec = spec_from_text(d.spec_yaml, path=f"{gains}:spec_yaml")
    except SpecError as exc:
        raise SpecError(["the spec stored in the NPZ does not validate: " + exc.problems[0]],
                        str(gains)) from None
    if spec.N_d != d.plant.N_d:
        raise SpecError([f"the stored spec has N_d = {spec.N_d}, the gains {d.plant.N_d}"],
                        str(gains))
    zeros = (np.zeros(spec.n), np.zeros(d.plant.N_d)) if zero_initial else (None, None)
    trace = simulate(spec, d.plant, d.F, d.L, d.E1k, d.E2k, steps=steps, seed=seed,
                     x0=zeros[0], xhat0=zeros[1])
    return d, spec, trace


def plot_design(d: LoadedDesign, spec, trace, directory: str | Path) -> list[Path]:
    """The four figures of a design and its simulation into ``directory``."""
    from . import plots

    out = Path(directory)
    files = [plots.plot_gamma_history(d.gamma_history, out / "gamma_history.png",
                                      f"{spec.name}: γ by iteration")]
    if trace is not None:
        files.append(plots.plot_states(trace, spec.n, out / "states.png"))
        files.append(plots.plot_errors(trace, spec.n, out / "errors.png"))
    files.append(plots.plot_schedule(d.plant.S, d.plant.T, [c.name for c in spec.sensors],
                                     [c.name for c in spec.actuators], out / "schedule.png"))
    return files


def _start_bound(spec):
    """(executor, future of the bound document without its gap) for this spec's plant."""
    from concurrent.futures import ThreadPoolExecutor

    from .bound import bound_summary
    from .periodic import plant_from_spec

    plant, _, E1k, E2k = plant_from_spec(spec)
    pool = ThreadPoolExecutor(1, thread_name_prefix="mrdesign-bound")
    return pool, pool.submit(lambda: bound_summary(plant, E1k, E2k)[0])


@single_blas_thread
def synth_file(spec_path: str | Path, out_prefix: str | Path | None = None,
               iterations: int | None = None, with_bound: bool = True,
               plot_dir: str | Path | None = None, progress=None, workers: int | None = None,
               phase=None):
    """Validate a spec, run Algorithm 1, compute the bound, write PREFIX.npz / PREFIX.json
    (and the γ history figure into ``plot_dir``). Returns (spec, result, JSON document).
    Nothing is written when anything before the write fails. ``progress`` and ``phase`` as
    in :func:`mrdesign.design.synthesize`; ``phase("optimality bound")`` too when the design
    is done before the bound.

    The bound depends on the plant only, so it is computed in a second thread while
    Algorithm 1 runs: its SDP solve (Clarabel releases the GIL) overlaps the design; its
    assembly in Python does not (the paper: 0.13-0.18 s for the bound; with the thread the
    issue's command takes about the same time with and without it: 2.78 s against 2.79 s,
    and 2.92 s against 2.83 s in a noisier half-hour, medians of 10 alternating runs each,
    session 8)."""
    from .design import synthesize
    from .results import write_design
    from .spec import load_spec

    s = load_spec(spec_path)
    if plot_dir is not None:
        from .plots import require_matplotlib
        require_matplotlib()
    pending = _start_bound(s) if with_bound else None
    try:
        result = synthesize(s, progress=progress, iterations=iterations,
                            workers="auto" if workers is None else workers, phase=phase)
    except BaseException:
        if pending is not None:
            pending[0].shutdown(wait=False, cancel_futures=True)
        raise
    bound_doc = None
    if pending is not None:
        from .bound import with_gap

        pool, future = pending
        try:
            if phase and not future.done():
                phase("optimality bound")
            bound_doc = with_gap(future.result(), result.gamma)
        finally:
            pool.shutdown(wait=False)
    prefix = out_prefix if out_prefix is not None else Path(spec_path).stem
    _, _, doc = write_design(result, prefix, bound_doc)
    if plot_dir is not None:
        from .plots import plot_gamma_history
        path = plot_gamma_history(result.gamma_history, Path(plot_dir) / "gamma_history.png",
                                  f"{s.name}: γ by iteration")
        doc["files"]["gamma_history_png"] = str(path)
    return s, result, doc

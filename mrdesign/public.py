"""The Python API: ``from mrdesign import load_spec, synthesize, analyze, simulate``.

Each function takes objects or file paths and returns a result object; none prints or exits.
Errors are :class:`~mrdesign.errors.MrDesignError` subclasses (``SpecError`` for bad input,
``SolverError`` when an SDP fails, ``ResultFileError`` for a bad NPZ).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Union

import numpy as np

from .spec import Spec, load_spec

if TYPE_CHECKING:                       # imported lazily: `import mrdesign` stays light
    from .analysis import AnalysisReport
    from .design import DesignResult
    from .results import LoadedDesign
    from .simulation import Trace

PathLike = Union[str, Path]


def _spec(spec: Spec | PathLike) -> Spec:
    return spec if isinstance(spec, Spec) else load_spec(spec)


def synthesize(spec: Spec | PathLike, *, iterations: int | None = None,
               progress: Callable[[int, int, float], None] | None = None,
               save: PathLike | None = None, workers: int | str = 1,
               phase: Callable[[str], None] | None = None) -> "DesignResult":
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
    from .design import synthesize as _synthesize

    result = _synthesize(_spec(spec), progress=progress, iterations=iterations, workers=workers,
                         phase=phase)
    if save is not None:
        from .results import write_design

        write_design(result, save, None)
    return result


def _loaded(design) -> "LoadedDesign":
    from .results import LoadedDesign, load_design

    if isinstance(design, LoadedDesign):
        return design
    if isinstance(design, (str, Path)):
        return load_design(design)
    return LoadedDesign(path="", F=design.F, L=design.L, plant=design.plant, E1k=design.E1k,
                        E2k=design.E2k, gamma=design.gamma,
                        gamma_history=np.asarray(design.gamma_history),
                        spec_yaml=design.spec.source_text)


def analyze(design: "DesignResult | LoadedDesign | PathLike", *,
            spec: Spec | PathLike | None = None, rtol: float = 1e-4) -> "AnalysisReport":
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

    Returns
    -------
    AnalysisReport
        ``ok`` and ``problems``; ``stability`` (monodromy spectral radii), ``gamma_lmi``
        (analysis LMI optimum), ``lifted_hinf_norm`` (AB13DD), ``certificate`` (an LMI
        solution checked by numpy eigenvalues; its ``gamma`` is the certified γ).
    """
    from .analysis import analyze_controller, analyze_design
    from .periodic import plant_from_spec

    d = _loaded(design)
    plant, E1k, E2k = d.plant, d.E1k, d.E2k
    if spec is not None:
        s = _spec(spec)
        plant, _, E1k, E2k = plant_from_spec(s)
        if (plant.M, plant.N_d, plant.m, plant.q) != (d.plant.M, d.plant.N_d, d.plant.m,
                                                      d.plant.q):
            from .errors import SpecError
            raise SpecError(["M, N_d, m or q differ from the design's"], s.path)
    if d.controller is not None:
        return analyze_controller(plant, d.controller, E1k, E2k, rtol=rtol)
    return analyze_design(plant, d.F, d.L, E1k, E2k, rtol=rtol)


def simulate(design: "DesignResult | LoadedDesign | PathLike", *, steps: int | None = None,
             seed: int | None = None, x0=None, xhat0=None) -> "Trace":
    """Simulate the multi-rate loop step by step with random noise (``mrdesign simulate``).

    Parameters
    ----------
    design : DesignResult, LoadedDesign or path
        An observer-based design; the spec stored with it gives the plant and the
        ``simulation`` defaults.
    steps, seed : int, optional
        Horizon and noise seed; default: the spec's ``simulation`` block.
    x0, xhat0 : array_like, optional
        Initial plant state (n) and observer state (n or N_d); default: the spec's.

    Returns
    -------
    Trace
        Arrays ``k, x, xhat, e, u, y, dv, dw, z`` (row k is time k; ``y`` is NaN where a
        sensor is not read) and ``gsim`` = ‖z‖₂/‖d‖₂.
    """
    from .errors import SpecError
    from .simulation import simulate as _simulate
    from .spec import spec_from_text

    d = _loaded(design)
    if d.F is None:
        raise SpecError(["simulate needs an observer-based design (F, L), not a controller"])
    s = design.spec if hasattr(design, "spec") else spec_from_text(d.spec_yaml)
    return _simulate(s, d.plant, d.F, d.L, d.E1k, d.E2k, steps=steps, seed=seed, x0=x0,
                     xhat0=xhat0)

"""mrdesign: observer-based controllers for multi-rate systems (Okajima, Arinaga & Hayashida 2023).

Library entry points::

    from mrdesign import load_spec, synthesize
    result = synthesize(load_spec("specs/paper.yaml"))
    result.gamma, result.F, result.L
"""

__version__ = "0.1.0"

from .errors import DesignError, MrDesignError, ResultFileError, SolverError, SpecError  # noqa: E402
from .spec import Spec, load_spec, spec_from_text  # noqa: E402


def synthesize(spec, progress=None, iterations=None):
    """Run Algorithm 1 on a :class:`Spec` (see :func:`mrdesign.design.synthesize`)."""
    from .design import synthesize as _synthesize

    return _synthesize(spec, progress=progress, iterations=iterations)


__all__ = ["__version__", "DesignError", "MrDesignError", "ResultFileError", "SolverError",
           "Spec", "SpecError", "load_spec", "spec_from_text", "synthesize"]

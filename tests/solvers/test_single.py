"""The compiled analysis' single-precision factor (_native/_schur.c, settings.hsd_single_*):
Schur-complement blocks from hsd.single_from unknowns on are factored in single precision,
each solve refined by conjugate gradients against H in double; when that cannot reach the
double-precision residual, H is factored in double for the rest of the solve."""


import numpy as np
import pytest

from mrdesign.lmi.blocks import margin_for
from mrdesign.settings import DEFAULTS
from mrdesign.solvers import ckernel
from tests.solvers.test_ckernel import _small_loop
from mrdesign.lmi.loop import Loop
from mrdesign.methods.analysis import Hints
from mrdesign.lmi.analysis import AnalysisLMI

#: single precision off, and on for this test's blocks (N = 8: 36 unknowns each)
DOUBLE = DEFAULTS.replace(hsd={"single_from": 0})
SINGLE = DEFAULTS.replace(hsd={"single_from": 36})

def _point(sol):
    """(y, iterations) of the compiled analysis' Solution, or None when it returned no point."""
    return None if sol.x is None else (sol.x, sol.iterations)



@pytest.fixture
def kernel(monkeypatch):
    monkeypatch.delenv(ckernel.ENV, raising=False)
    if ckernel._load() is None:
        pytest.skip("the C extension is not built")
    if ckernel.use_blas(True) is not True:
        pytest.skip("scipy's BLAS capsules are not there")
    assert ckernel._load().mrd_blas_set() == 2        # single precision registered too


def _lmi(seed, M):

    Acl, Bcl, E1k, E2k, nu = _small_loop(seed, M=M, N=8)
    return AnalysisLMI(Acl, Bcl, E1k, E2k, margin_for(nu)), nu


@pytest.mark.parametrize("seed, M", [(60, 6), (61, 12), (62, 3)])
def test_single_precision_reaches_the_double_optimum(seed, M, kernel):
    """The same γ² as the double factor's to 1e-7 and at the lifted norm, its point inside
    the LMI by numpy eigenvalues; not the double factor's point to the last bit (so the
    single factor did the work)."""

    lmi, nu = _lmi(seed, M)
    (y_d, its_d), (y_s, its_s) = (_point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, 1e-10, settings=st))
                                  for st in (DOUBLE, SINGLE))
    assert not np.array_equal(y_s, y_d)
    assert abs(its_s - its_d) <= 2
    g2 = []
    for y in (y_d, y_s):
        yr = lmi.restore_margin(y)
        assert np.linalg.eigvalsh(lmi.C + lmi.adj(yr))[:, 0].min() >= 0
        g2.append(yr[-1])
    assert g2[1] == pytest.approx(g2[0], rel=1e-7)
    assert nu * (1 - 1e-9) <= np.sqrt(g2[1]) <= nu * (1 + 1e-6)


@pytest.mark.parametrize("field, value", [("single_rtol", 0.0), ("single_steps", 0)])
def test_a_single_precision_solve_that_fails_hands_over_to_double(field, value, kernel):
    """With a residual no solve reaches (rtol 0) or no refinement allowed, the first solve
    fails and the rest is the double factor's: the double-only point to the last bit."""
    lmi, _ = _lmi(61, 12)
    failing = SINGLE.replace(hsd={field: value})
    y_d, its_d = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, 1e-10, settings=DOUBLE))
    y_f, its_f = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, 1e-10, settings=failing))
    assert its_f == its_d and np.array_equal(y_f, y_d)


def test_single_precision_only_from_its_block_size(kernel):
    """Blocks below hsd.single_from are factored in double: the double-only point exactly."""
    lmi, _ = _lmi(60, 6)
    y_d, _ = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, 1e-10, settings=DOUBLE))
    y_s, _ = _point(ckernel.analysis_hsd(lmi.W, lmi.C, 1, 1e-10,
                                  settings=DEFAULTS.replace(hsd={"single_from": 37})))
    assert np.array_equal(y_s, y_d)


def test_large_loops_are_analysed_in_the_previous_Ps_coordinates_first(kernel):
    """Given a previous P, loops in the single-precision regime try the congruence-scaled
    form first (structured.congruence_first), others the form that worked last; both reach the
    lifted norm."""
    from mrdesign.methods.analysis import analysis_lmi

    Acl, Bcl, E1k, E2k, nu = _small_loop(63, M=6, N=8)
    _, P0, _ = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=SINGLE, hints=Hints(stable=True))
    methods, gammas = [], []
    for st in (SINGLE, SINGLE.replace(structured={"congruence_first": False}),
               DEFAULTS.replace(hsd={"single_from": 37})):
        g, _, info = analysis_lmi(Loop(Acl, Bcl, E1k, E2k), nu, settings=st, hints=Hints(stable=True, P_prev=P0, structured_first="structured"))
        methods.append(info.method)
        gammas.append(g)
    assert methods == ["structured (congruence-scaled)", "structured", "structured"]
    assert gammas == pytest.approx([nu] * 3, rel=1e-6)

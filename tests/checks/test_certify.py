"""The final certificate from the design's own P (mrdesign.checks.verify.certify, moved_inside):
an analysis P a little outside (A) is moved inside in numpy, no LMI solved; every
certificate is checked again here by numpy eigenvalues of (A)."""

from __future__ import annotations

import numpy as np
import pytest

import mrdesign.checks.verify as analysis
from mrdesign.plant.lifting import lifted_norm
from mrdesign.methods.analysis import certificate_lmi
from mrdesign.plant.periodic import closed_loop
from mrdesign.settings import DEFAULTS
from mrdesign.lmi.loop import Loop
from mrdesign.lmi.analysis import AnalysisLMI


@pytest.fixture(scope="module")
def loop(paper_result):
    """The paper's final loop and the P of its certificate (the last analysis P, moved
    inside if it was not: it is valid at ν (1 + 1e-6))."""
    r = paper_result
    Acl, Bcl = closed_loop(r.plant, r.F, r.L)
    nu = lifted_norm(Acl, Bcl, r.E1k, r.E2k)
    cert = r.verification.certificate
    assert cert.valid and cert.status.startswith("analysis P")
    return Acl, Bcl, r.E1k, r.E2k, nu, cert.P


def _proof(cert, Acl, Bcl, E1k, E2k):
    """The largest eigenvalue of (A) over k and the smallest of the P_k, recomputed."""
    top = max(np.linalg.eigvalsh(AnalysisLMI(Acl, Bcl, E1k, E2k, 0.0).block(cert.P, k, cert.gamma))[-1]
              for k in range(cert.P.shape[0]))
    return top, np.linalg.eigvalsh(cert.P)[:, 0].min()


def _no_lmi(*args, **kwargs):
    raise AssertionError("no certificate LMI should be solved")


def test_an_infeasible_hint_is_moved_inside_without_any_lmi(loop, monkeypatch):
    """P - δQ (Q_k = Acl_k'Q_{k+1}Acl_k + I) fails the check at every rtol; certify moves it
    back along Q and certifies the smallest γ_c, ν (1 + 1e-6)."""
    Acl, Bcl, E1k, E2k, nu, P = loop
    Q = analysis.periodic_lyapunov(Acl)
    assert analysis.check_certificate(P, nu * (1 + 1e-6), Acl, Bcl, E1k, E2k).valid
    bad = P - 1e-3 * Q
    for rtol in DEFAULTS.verify.certificate_rtols:
        assert not analysis.check_certificate(bad, nu * (1 + rtol), Acl, Bcl, E1k, E2k).valid
    monkeypatch.setattr(analysis, "certificate_lmi", _no_lmi)
    cert = analysis.certify(Acl, Bcl, E1k, E2k, nu, P_hint=bad)
    assert cert.valid and cert.status == "analysis P, moved inside"
    assert cert.gamma == nu * (1 + DEFAULTS.verify.certificate_rtols[0])
    top, pmin = _proof(cert, Acl, Bcl, E1k, E2k)
    assert top < 0 < pmin and top == cert.lmi_max_eigenvalue


def test_moved_inside_does_not_worsen_a_valid_p(loop):
    Acl, Bcl, E1k, E2k, nu, P = loop
    g = nu * (1 + 1e-5)
    before = analysis.check_certificate(P, g, Acl, Bcl, E1k, E2k)
    after = analysis.moved_inside(P, analysis.periodic_lyapunov(Acl), g, Acl, Bcl, E1k, E2k)
    assert before.valid and after.valid
    assert after.lmi_max_eigenvalue <= before.lmi_max_eigenvalue


def test_a_hint_valid_only_at_a_larger_rtol_leaves_the_lmi_a_try(loop, monkeypatch):
    """The hint (the centred certificate at ν (1 + 1e-3)) certifies that γ_c only: the
    certificate LMI is tried for the smaller rtols (within POLISH_S) and wins; with the LMI
    failing, the hint's certificate is kept."""
    Acl, Bcl, E1k, E2k, nu, _ = loop
    big = DEFAULTS.verify.certificate_rtols[-1]
    bad, _, _ = certificate_lmi(Loop(Acl, Bcl, E1k, E2k), nu * (1 + big))   # centred at 1e-3
    Q = analysis.periodic_lyapunov(Acl)
    for rtol in DEFAULTS.verify.certificate_rtols[:-1]:
        g = nu * (1 + rtol)
        assert not analysis.check_certificate(bad, g, Acl, Bcl, E1k, E2k).valid
        assert not analysis.moved_inside(bad, Q, g, Acl, Bcl, E1k, E2k).valid
    cert = analysis.certify(Acl, Bcl, E1k, E2k, nu, P_hint=bad)
    assert cert.valid and cert.gamma < nu * (1 + big) and "analysis P" not in cert.status
    top, pmin = _proof(cert, Acl, Bcl, E1k, E2k)
    assert top < 0 < pmin

    def failing(*args, **kwargs):
        raise analysis.SolverError("certificate LMI (A)", "time_limit")

    monkeypatch.setattr(analysis, "certificate_lmi", failing)
    cert = analysis.certify(Acl, Bcl, E1k, E2k, nu, P_hint=bad)
    assert cert.valid and cert.gamma == nu * (1 + big) and cert.status == "analysis P"
    top, pmin = _proof(cert, Acl, Bcl, E1k, E2k)
    assert top < 0 < pmin

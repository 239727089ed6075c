"""The periodic bounded-real Riccati solution (mrdesign.plant.riccati): it solves its
equation at every k, it puts every block of the analysis LMI (A) at γ on the boundary
(positive semidefinite, singular, by numpy eigenvalues), and there is none at or below the
exact norm."""

import numpy as np
import pytest

from mrdesign.plant.lifting import lifted_norm
from mrdesign.plant.riccati import periodic_riccati, residual
from mrdesign.lmi.analysis import AnalysisLMI

from tests.support import random_periodic


@pytest.mark.parametrize("seed, M", [(1, 1), (2, 3), (3, 6)])
def test_the_solution_solves_the_equation_and_is_on_the_lmi_boundary(seed, M):
    Acl, Bcl, E1, E2 = random_periodic(np.random.default_rng(seed), M, 4, 2, 3)
    g = lifted_norm(Acl, Bcl, E1, E2) * 1.01
    P = periodic_riccati(Acl, Bcl, E1, E2, g)
    assert residual(Acl, Bcl, E1, E2, P, g) < 1e-9
    assert np.linalg.eigvalsh(P)[:, 0].min() > 0
    lmi = AnalysisLMI(Acl, Bcl, E1, E2, 0.0)
    ev = np.linalg.eigvalsh(lmi.C + lmi.adj(lmi.pack(P, g * g)))
    scale = np.abs(ev).max()
    assert ev[:, 0].min() > -1e-9 * scale                # inside (A) at γ ...
    assert np.abs(ev[:, 0]).max() < 1e-9 * scale         # ... on its boundary


def test_there_is_no_solution_at_or_below_the_norm():
    Acl, Bcl, E1, E2 = random_periodic(np.random.default_rng(4), 3, 4, 2, 3)
    g = lifted_norm(Acl, Bcl, E1, E2)
    with pytest.raises(np.linalg.LinAlgError):
        periodic_riccati(Acl, Bcl, E1, E2, 0.98 * g)

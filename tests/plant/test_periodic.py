"""The design plant (zero and hold models) and the closed loop against direct simulation."""

import numpy as np

from mrdesign.plant.periodic import closed_loop, design_plant, monodromy, plant_from_spec
from mrdesign.spec.schedule import Schedule


def _simulate_hold(spec, sch, u_cmd, dv, x0, steps):
    """The physical plant with inputs that hold their last value between updates."""
    x, held, xs = x0.copy(), np.zeros(spec.m), []
    for k in range(steps):
        t = sch.T[k % sch.M]
        held = np.where(t > 0, u_cmd[k], held)
        x = spec.A @ x + spec.B @ held + spec.B2 @ dv[k]
        xs.append(x)
    return np.array(xs)


def test_hold_model_reproduces_held_inputs(paper_spec):
    spec = paper_spec
    sch = Schedule.from_channels(spec.sensors, spec.actuators)
    pl = design_plant(spec.A, spec.B, spec.B2, spec.C, spec.D, sch, "hold")
    assert pl.N_d == 5
    rng = np.random.default_rng(1)
    steps = 30
    u, dv, x0 = rng.normal(size=(steps, 2)), rng.normal(size=(steps, 2)), rng.normal(size=3)
    ref = _simulate_hold(spec, sch, u, dv, x0, steps)
    xa = np.concatenate([x0, np.zeros(2)])
    for k in range(steps):
        kk = k % pl.M
        xa = pl.Ak[kk] @ xa + pl.Bk[kk] @ u[k] + pl.B2k[kk] @ dv[k]
        np.testing.assert_allclose(xa[:3], ref[k], atol=1e-12)


def test_zero_model_and_measurements(paper_spec):
    pl, sch, E1k, E2k = plant_from_spec(paper_spec)
    assert pl.N_d == 3 and E1k.shape == (12, 3, 6) and not E2k.any()
    for k in range(12):
        np.testing.assert_array_equal(pl.Bk[k], paper_spec.B @ np.diag(sch.T[k]))
        np.testing.assert_array_equal(pl.Ck[k], np.diag(sch.S[k]) @ paper_spec.C)


def test_closed_loop_equals_observer_recursion(paper_spec):
    """[x; e] of docs/method.md §3 against the plant and observer simulated separately."""
    pl, _, _, _ = plant_from_spec(paper_spec)
    rng = np.random.default_rng(2)
    F = rng.normal(size=(12, pl.m, pl.N_d)) * 0.3
    L = rng.normal(size=(12, pl.N_d, pl.q)) * 0.3
    Acl, Bcl = closed_loop(pl, F, L)
    x, xh = rng.normal(size=3), np.zeros(3)
    s = np.concatenate([x, x - xh])
    for k in range(24):
        kk = k % 12
        dv, dw = rng.normal(size=2), rng.normal(size=2)
        u = -F[kk] @ xh
        y = pl.Ck[kk] @ x + pl.Dk[kk] @ dw
        x_next = pl.Ak[kk] @ x + pl.Bk[kk] @ u + pl.B2k[kk] @ dv
        xh = pl.Ak[kk] @ xh + pl.Bk[kk] @ u + L[kk] @ (y - pl.Ck[kk] @ xh)
        x = x_next
        s = Acl[kk] @ s + Bcl[kk] @ np.concatenate([dv, dw])
        np.testing.assert_allclose(s, np.concatenate([x, x - xh]), atol=1e-9)


def test_monodromy_order():
    A = np.array([[[0, 1], [0, 0]], [[0, 0], [1, 0]]], dtype=float)
    np.testing.assert_array_equal(monodromy(A), A[1] @ A[0])

"""Problem 1 over a family of plants: one set of gains F_k, L_k for every model's fixed P.

With every model's analysis P^(j) fixed, each model's (A) is affine in the shared gains, so the
joint problem (minimise t subject to (A) of every model at γ_j² ≤ t) is an LMI. As for one
model it separates by k: block k's variables (γ_k², F̂_k, L̂_k) are the same in every model's
block k, so block k of the family is the models' blocks k together, and the family's bound is
the largest γ_k². They are solved by the barrier method on the stacked slacks
(:func:`mrdesign.solvers.barrier.stacked_blocks`: each gain enters every model's block as a
rank-two term, so its Newton system is the sum of the models'), from the old gains; when it
fails, block by block by Clarabel with one PSD cone per model. With ``design.max_rho`` each
model's decay-rate LMI (:mod:`mrdesign.lmi.decay`, its Q fixed) joins the block, without γ².
"""

from __future__ import annotations

import time

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.linalg.sparse import CSC
from mrdesign.lmi.decay import conic_slack
from mrdesign.lmi.problem1 import Problem1, Problem1Structure
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers import barrier
from mrdesign.solvers.backends import SolveInfo
from mrdesign.solvers.conic import OPTIMAL, OPTIMAL_INACCURATE, solve_psd_conic


def stacked_block(problems: list[Problem1], k: int, margin_rel: float, decay=()):
    """Block k of every model's Problem 1 as one conic problem (q, A, b, sizes) in the
    shared variables (γ_k², F̂_k, L̂_k) of :meth:`Problem1.conic_block`; ``decay``: the
    decay-rate LMIs' cones of this block ((A, b, sizes) of :func:`conic_slack`) after them."""
    rows, cols, vals, bs, sizes = [], [], [], [], []
    offset = 0
    parts = [prob.conic_block(k, prob.mu(margin_rel)) for prob in problems]
    q = parts[0][0]
    for A, b, size in [p[1:] for p in parts] + list(decay):
        r, c, v = A.coo()
        rows.append(r + offset)
        cols.append(c)
        vals.append(v)
        bs.append(b)
        sizes += size
        offset += A.shape[0]
    A = CSC.from_coo(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                     (offset, q.size))
    return q, A, np.concatenate(bs), sizes


def family_problem1(problems: list[Problem1], what: str, options=None,
                    settings: Settings = DEFAULTS, decay=()):
    """Problem 1 of a family (one :class:`Problem1` per model, each at its own P and γ
    reference, the same old gains): (F, L, γ bound over the family, SolveInfo). ``decay``:
    (DecayLMI, Q) per model for ``design.max_rho``. A block that fails keeps the old gains
    (status ``optimal_inaccurate``); SolverError when every block fails."""
    plant = problems[0].plant
    M, N, m, q = plant.M, plant.N_d, plant.m, plant.q
    F = np.zeros((M, m, N))
    L = np.zeros((M, N, q))
    active = problems[0].active()
    worst, bound, failed, t0 = OPTIMAL, 0.0, [], time.perf_counter()
    decay_data = [(Problem1Structure(p.plant, active), lmi, Q)
                  for p, (lmi, Q) in zip(problems, decay)]
    decay_data = [(st, lmi.barrier_blocks(st, Q)) for st, lmi, Q in decay_data]
    for r, k in enumerate(active):
        ta, sa = np.flatnonzero(plant.T[k]), np.flatnonzero(plant.S[k])
        nvar = len(ta) * N + N * len(sa)
        cones = [conic_slack(S0[r], a[r], b[r], nvar) for _, (S0, a, b) in decay_data]
        data = stacked_block(problems, k, settings.lmi.margin_rel, cones)
        sol = None
        for extra in ({}, settings.clarabel.block_retry):
            sol = solve_psd_conic(*data, {**(options or {}), **extra},
                                  defaults=settings.clarabel.defaults)
            if sol.status in (OPTIMAL, OPTIMAL_INACCURATE):
                break
        if sol.status not in (OPTIMAL, OPTIMAL_INACCURATE):
            if not problems[0].has_old_gains:
                raise SolverError(what, sol.status, f"block k = {k}")
            failed.append(k)
            F[k], L[k] = problems[0].F_old[k], problems[0].L_old[k]
            worst = OPTIMAL_INACCURATE
            continue
        x = sol.x
        F[k][ta, :] = x[1:1 + len(ta) * N].reshape(len(ta), N)
        L[k][:, sa] = x[1 + len(ta) * N:].reshape(N, len(sa))
        if sol.status != OPTIMAL:
            worst = OPTIMAL_INACCURATE
        bound = max(bound, float(x[0]))
    if active and len(failed) == len(active):
        raise SolverError(what, "numerical_error", "every block failed")
    return (F, L, float(np.sqrt(max(bound, 0.0))),
            SolveInfo(what, worst, time.perf_counter() - t0, "clarabel (family)"))


def family_barrier(problems: list[Problem1], what: str, settings: Settings = DEFAULTS,
                   decay=(), split: barrier.Split | None = None):
    """Every active block of the family's Problem 1 at once by the barrier method, from the
    old gains: (F, L, γ bound, SolveInfo); SolverError when it fails. ``decay``: (DecayLMI,
    Q) per model, whose slacks join (A)'s (without γ²). With a ``split`` the blocks run in
    its batches side by side in its pool (the same result)."""
    first = problems[0]
    plant, active = first.plant, first.active()
    t0 = time.perf_counter()
    structures = [Problem1Structure(p.plant, active) for p in problems]
    S0, a, b = [], [], []
    for prob, st in zip(problems, structures):
        mu = prob.mu(settings.lmi.margin_rel)
        S0.append(prob.x0(st.ks, mu))
        ar = np.zeros_like(st.b)
        ar[:, :, 2 * plant.N_d + plant.n_d:] = st.U @ np.swapaxes(
            prob.P[(st.ks + 1) % plant.M], 1, 2)                  # the P_j u_i
        a.append(ar)
        b.append(st.b)
    for st_m, (lmi, Q) in zip(structures, decay):
        S0_d, a_d, b_d = lmi.barrier_blocks(st_m, Q)
        S0.append(S0_d)
        a.append(a_d)
        b.append(b_d)
    with_gamma = np.arange(len(S0)) < len(problems)
    st = structures[0]
    n2, o = 2 * plant.N_d, 2 * plant.N_d + plant.n_d
    try:
        sol = barrier.stacked_blocks(np.stack(S0, 1), np.stack(a, 1), np.stack(b, 1),
                                     slice(n2, o), st.gather(first.F_old, first.L_old),
                                     st.active, max(p.gamma_ref for p in problems) ** 2,
                                     settings, with_gamma, split)
    except SolverError as exc:
        raise SolverError(what, exc.status, f"barrier method: {exc.detail}") from None
    F, L = st.scatter(sol.x[:, 1:], first.F_old.shape, first.L_old.shape)
    bound = float(np.sqrt(max(float(sol.x[:, 0].max()), 0.0)))
    return F, L, bound, SolveInfo(what, sol.status, time.perf_counter() - t0, "barrier (family)")

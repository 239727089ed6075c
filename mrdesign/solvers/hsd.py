"""A homogeneous self-dual interior-point method for cone programs over M equal-size PSD
cones, with a caller's KKT solver; all cones batched in numpy.

    minimise c'x  s.t.  G x + s = h,  s ≽ 0 (M symmetric s×s blocks)
    maximise -<h, z>  s.t.  G'z + c = 0,  z ≽ 0

This is the algorithm of CVXOPT's ``conelp`` (L. Vandenberghe, "The CVXOPT linear and quadratic
cone program solvers", 2010, §7): the self-dual embedding in (x, z, τ, s, κ), Nesterov-Todd
scaling W (W(u) = r'ur per block, λ = W z = W⁻ᵀs diagonal), Mehrotra's predictor-corrector
(σ = (1 - α_aff)³, step 0.99 of the way to the boundary), ported for this one cone type with
every per-cone operation batched (``conelp`` loops over cones and their columns in Python:
17-21 ms of each of its iterations on `bench/specs/m60-n6.yaml`). The differences: the start
is always the default one (the two least-squares problems of the KKT system with W = I); the
stopping rule separates the residuals, the primal one (the point's feasibility) asked for to
``hsd.ptol``, the dual one (the multipliers', which stall near 1e-5 with normal-equation KKT
solvers) to ``hsd.dtol``; a solve that stalls far from the tolerance is abandoned
(``hsd.stall``); and conelp's iterative refinement of each Newton solve is optional
(``hsd.refinement``, off: the caller's KKT solver refines itself).

Its stopping rule and steps are the ``hsd_*`` fields of :class:`mrdesign.settings.Settings`.
When the rule is not met (out of iterations, or a stall), the last point whose primal residual
met ``hsd.ptol``, whose relative gap was within ``hsd.reltol_ok`` and whose dual residual within
``hsd.dtol_ok`` is returned, if there was one: the dual residual of these normal-equation steps
can grow while the primal point converges, and the caller checks that point's γ against the
exact norm. Such a point is returned at once when neither its gap nor its dual residual is
half of what they were at such a point ``hsd.stall_ok`` iterations before: the iterates have
stagnated near the optimum, and the next ones are no better.

The caller's ``kkt(r, rti)`` returns ``f(bx, bz) -> (ux, W uz)`` solving
[[0, G'], [G, -W'W]] [ux; uz] = [bx; bz] for the scaling given by the stacked r and r⁻ᵀ.
"""

from __future__ import annotations

import numpy as np

from mrdesign.errors import SolverError
from mrdesign.settings import DEFAULTS, Settings
from mrdesign.solvers.solution import (INFEASIBLE, MAX_ITERATIONS, NUMERICAL_ERROR, OPTIMAL,
    OPTIMAL_INACCURATE, STALLED, UNBOUNDED, Solution)

#: what its errors say they are about
WHAT = "HSD method"


def _sym(X):
    return 0.5 * (X + np.swapaxes(X, -1, -2))


def _dot(X, Y) -> float:
    return float(np.einsum("kij,kij->", X, Y))


def _tr(X):
    return np.swapaxes(X, -1, -2)


def _max_step(X) -> float:
    """min {t | X + tI ≽ 0} over all blocks."""
    return float(-np.linalg.eigvalsh(X)[:, 0].min())


def _scaling(s, z):
    """Nesterov-Todd scaling of (s, z): (r, rti, λ) with r'z r = diag(λ) = r⁻¹ s r⁻ᵀ."""
    Ls = np.linalg.cholesky(s)
    Lz = np.linalg.cholesky(z)
    U, lam, Vt = np.linalg.svd(_tr(Lz) @ Ls)
    sq = np.sqrt(lam)
    r = np.linalg.solve(_tr(Lz), U) * sq[:, None, :]
    rti = (Lz @ U) / sq[:, None, :]
    return r, rti, lam


def solve_cyclic(lmi, kkt, compiled: dict, settings: Settings = DEFAULTS) -> Solution:
    """min y[-1] s.t. C_k + 𝒜_k*(y) ≽ 0 (k = 0..M-1) for a cyclic operator 𝒜* given by
    W (M, N, s): 𝒜_k*(y) = -W_k'P_{k+1}W_k + [P_k 0; 0 0] + y[-1]·[0 0; 0 I], P the packed
    symmetric N×N blocks of y. ``lmi`` has W, C, nv, N, s, npar and the operator's ``adj``
    and ``op`` (:class:`mrdesign.lmi.analysis.AnalysisLMI` does). Solved by the compiled
    kernel (_native/_hsd.c, :func:`mrdesign.solvers.ckernel.analysis_hsd`, with ``compiled``'s
    refine, ridge and centre) when it is built and the blocks fit, else by :func:`solve` with
    the caller's ``kkt``. Raises SolverError when neither returns a point."""
    from contextlib import nullcontext

    from threadpoolctl import threadpool_limits

    from mrdesign.linalg.blas import blas_threads
    from mrdesign.solvers import ckernel

    if lmi.s <= ckernel.MAX_BLOCK and ckernel.available():
        threads = blas_threads(settings, lmi.npar)
        # large blocks, when settings.structured.threads asks for it: the Schur complement's
        # factorisation (BLAS-3 on blocks of hundreds of unknowns, which scales with cores) is
        # most of the time; the rest stays on one thread
        with threadpool_limits(limits=threads, user_api="blas") if threads > 1 else nullcontext():
            sol = ckernel.analysis_hsd(lmi.W, lmi.C, compiled["refine"], compiled["ridge"],
                                       compiled["centre"], settings)
        if sol.x is None:
            raise SolverError(f"{WHAT} (compiled)", sol.status)
        return sol
    c = np.zeros(lmi.nv)
    c[-1] = 1.0
    try:
        return solve(c, lambda x: -lmi.adj(x), lambda Z: -lmi.op(Z), lmi.C, kkt, settings)
    except np.linalg.LinAlgError as exc:
        raise SolverError(WHAT, NUMERICAL_ERROR, str(exc)) from None


def solve(c: np.ndarray, G, Gt, h: np.ndarray, kkt, settings: Settings = DEFAULTS):
    """The primal x of the cone program above as a :class:`Solution` (``optimal``, or
    ``optimal_inaccurate`` for the last point within the looser tolerances, module
    docstring). ``G(x)`` returns the stacked symmetric blocks of G x, ``Gt(Z)`` the vector
    G'Z, h is (M, s, s); ``kkt`` as in the module docstring; the ``hsd_*`` fields of
    ``settings`` stop it. Raises :class:`mrdesign.errors.SolverError` (status
    ``infeasible``, ``unbounded``, ``stalled``, ``max_iterations`` or ``numerical_error``)."""
    import time

    t0 = time.perf_counter()
    run = _Embedding(c, G, Gt, h, kkt, settings)
    for it in range(settings.hsd.max_iter + 1):
        done = run.verdict(it)
        if done is not None:
            x, its = done
            status = OPTIMAL if done is not run.saved else OPTIMAL_INACCURATE
            return Solution(status, x, iterations=its, time=time.perf_counter() - t0)
        run.step(it)
    raise SolverError(WHAT, MAX_ITERATIONS, f"no convergence in {settings.hsd.max_iter} "
                                            f"iterations")


class _Embedding:
    """The iterates of the self-dual embedding (x, s, z, τ, κ) and their scaling."""

    def __init__(self, c, G, Gt, h, kkt, settings: Settings):
        self.c, self.G, self.Gt, self.h, self.kkt, self.st = c, G, Gt, h, kkt, settings
        M, s, _ = h.shape
        self.M, self.s = M, s
        self.saved = None       # the last point within reltol_ok and dtol_ok: returned on a stall
        self.ok = {}            # (relative gap, dual residual) at the iterations of such points
        self.history = []       # the relative gaps
        eye = np.eye(s)
        self.resx0 = max(1.0, float(np.linalg.norm(c)))
        self.resz0 = max(1.0, float(np.sqrt(_dot(h, h))))
        # default start: the least-squares points of the KKT system with W = I
        ident = np.broadcast_to(eye, (M, s, s)).copy()
        f = kkt(ident, ident)
        x, Wuz = f(np.zeros_like(c), h)
        sv = -Wuz                                      # s = h - G x
        _, z = f(-c, np.zeros_like(h))
        ts, tz = _max_step(sv), _max_step(z)
        nrms, nrmz = np.sqrt(_dot(sv, sv)), np.sqrt(_dot(z, z))
        if ts >= -settings.hsd.start_shift * max(nrms, 1.0):
            sv = sv + (1.0 + ts) * eye
        if tz >= -settings.hsd.start_shift * max(nrmz, 1.0):
            z = z + (1.0 + tz) * eye
        self.x, self.sv, self.z = x, sv, z
        self.tau = self.kappa = 1.0
        self.gap = _dot(sv, z)
        self.r = self.rti = self.lam = None
        self.dg = self.dgi = self.lt = None

    def verdict(self, it: int):
        """The residuals at iteration ``it``: (x, iterations) when it stops there, None to
        go on; SolverError when the problem is infeasible or the method gives up."""
        st, c, h, x, z, tau = self.st, self.c, self.h, self.x, self.z, self.tau
        hrx = -self.Gt(z)
        self.rx = hrx - tau * c
        resx = float(np.linalg.norm(self.rx)) / tau
        hrz = self.G(x) + self.sv
        self.rz = hrz - tau * h
        resz = float(np.sqrt(_dot(self.rz, self.rz))) / tau
        cx, hz = float(c @ x), _dot(h, z)
        self.rt = self.kappa + cx + hz
        pcost, dcost = cx / tau, -hz / tau
        gap = self.gap
        relgap = gap / -pcost if pcost < 0 else (gap / dcost if dcost > 0 else None)
        pres, dres = resz / self.resz0, resx / self.resx0
        if pres <= st.hsd.ptol and dres <= st.hsd.dtol and relgap is not None \
                and relgap <= st.hsd.reltol:
            return x / tau, it
        if pres <= st.hsd.ptol and dres <= st.hsd.dtol_ok and relgap is not None \
                and relgap <= st.hsd.reltol_ok:
            self.saved = (x / tau, it)
            # stagnant near the optimum (the dual residual stuck above dtol, the gap no
            # longer falling): this point is as good as the next ones
            before = self.ok.get(it - st.hsd.stall_ok) if st.hsd.stall_ok > 0 else None
            if before is not None and relgap > 0.5 * before[0] and dres > 0.5 * before[1]:
                return self.saved
            self.ok[it] = (relgap, dres)
        if hz < 0 and float(np.linalg.norm(hrx)) / self.resx0 / -hz <= st.hsd.inftol:
            raise SolverError(WHAT, INFEASIBLE, "primal infeasible")
        if cx < 0 and float(np.sqrt(_dot(hrz, hrz))) / self.resz0 / -cx <= st.hsd.inftol:
            raise SolverError(WHAT, UNBOUNDED, "dual infeasible")
        if it == st.hsd.max_iter:
            if self.saved is not None:
                return self.saved
            raise SolverError(WHAT, MAX_ITERATIONS,
                              f"no convergence in {st.hsd.max_iter} iterations")
        # far from the tolerance and no longer converging (the gap not halved in hsd.stall
        # iterations): give up early, the caller has another solver
        if relgap is not None:
            self.history.append(relgap)
            if (it >= st.hsd.stall_from and relgap > 100 * st.hsd.reltol
                    and relgap > 0.5 * self.history[-1 - st.hsd.stall]):
                if self.saved is not None:
                    return self.saved
                raise SolverError(WHAT, STALLED, f"stalled at a relative gap of {relgap:.1e}")
        return None

    def _newton(self, f3):
        """The Newton system of the embedding at the current scaling, by two KKT solves
        (conelp's f6, with ``hsd.refinement`` steps of iterative refinement)."""
        c, h, r, rti, lam = self.c, self.h, self.r, self.rti, self.lam
        dg, dgi, lt = self.dg, self.dgi, self.lt
        rT, rtiT = _tr(r), _tr(rti)
        lsum = lam[:, :, None] + lam[:, None, :]            # λ_i + λ_j
        x1, z1 = f3(-c, h)
        x1, z1 = dgi * x1, dgi * z1
        th = rtiT @ h @ rti                                 # W⁻ᵀ h
        z1z1 = 1.0 + _dot(z1, z1)

        def f6_no_ir(bx, bz, btau, bs, bkappa):
            bs = -2.0 * bs / lsum                           # s := -λ⁻¹∘s
            bz = -(bz + r @ bs @ rT)                        # z := -(z + Wᵀs)
            ux, uz = f3(bx, bz)
            k = -bkappa / lt
            t = btau + k / dgi
            t = dgi * (t + float(c @ ux) + _dot(th, uz)) / z1z1
            ux = ux + t * x1
            uz = uz + t * z1
            return ux, uz, t, bs - uz, k - t

        def residual(ux, uz, utau, us, ukappa, vx, vz, vtau, vs, vkappa):
            # the right-hand side minus the embedding's operator at u (conelp's res)
            wz3 = rti @ uz @ rtiT                           # W⁻¹ uz
            vx = vx - self.Gt(wz3) - c * (utau / dg)
            vz = vz + self.G(ux) - h * (utau / dg) + r @ us @ rT
            vtau = vtau + dg * ukappa + float(c @ ux) + _dot(h, wz3)
            vs = vs + 0.5 * lsum * (us + uz)
            vkappa = vkappa + lt * (utau + ukappa)
            return vx, vz, vtau, vs, vkappa

        def f6(bx, bz, btau, bs, bkappa):
            u = f6_no_ir(bx, bz, btau, bs, bkappa)
            for _ in range(self.st.hsd.refinement):
                d = f6_no_ir(*residual(*u, bx, bz, btau, bs, bkappa))
                u = tuple(a + b for a, b in zip(u, d))
            return u
        return f6

    def step(self, it: int) -> None:
        """One predictor-corrector step (Mehrotra) and the scaling update."""
        try:
            if it == 0:
                self.r, self.rti, self.lam = _scaling(self.sv, self.z)
                self.dg, self.dgi = np.sqrt(self.kappa / self.tau), np.sqrt(self.tau / self.kappa)
                self.lt = np.sqrt(self.tau * self.kappa)
            f3 = self.kkt(self.r, self.rti)
        except (np.linalg.LinAlgError, ArithmeticError) as exc:
            raise SolverError(WHAT, NUMERICAL_ERROR, f"singular KKT system: {exc}") from None
        f6 = self._newton(f3)
        M, s, lam, lt = self.M, self.s, self.lam, self.lt
        lam2 = lam * lam
        mu = (float(lam2.sum()) + lt * lt) / (M * s + 1)
        sigma = 0.0
        ws3 = wkappa3 = None                                # the affine step's product terms
        for i in (0, 1):
            ds = np.zeros((M, s, s))
            idx = np.arange(s)
            ds[:, idx, idx] = lam2
            dkappa = lt * lt
            if i == 1:
                ds += ws3
                ds[:, idx, idx] -= sigma * mu
                dkappa += wkappa3 - sigma * mu
            dx, dz, dtau, ds, dkappa = f6((1.0 - sigma) * self.rx, (1.0 - sigma) * self.rz,
                                          (1.0 - sigma) * self.rt, ds, dkappa)
            if i == 0:
                ws3 = 0.5 * (ds @ dz + dz @ ds)             # ds∘dz
                wkappa3 = dtau * dkappa
            isq = 1.0 / np.sqrt(lam[:, :, None] * lam[:, None, :])
            dss, dzs = _sym(ds * isq), _sym(dz * isq)       # scaled by λ^{-1/2}
            if i == 0:
                ts, tz = _max_step(dss), _max_step(dzs)
            else:
                sigs, Qs = np.linalg.eigh(dss)
                sigz, Qz = np.linalg.eigh(dzs)
                ts, tz = float(-sigs.min()), float(-sigz.min())
            tt, tk = -dtau / lt, -dkappa / lt
            tmax = max(0.0, ts, tz, tt, tk)
            if tmax == 0.0:
                step = 1.0
            else:
                step = min(1.0, (1.0 if i == 0 else self.st.hsd.step) / tmax)
            if i == 0:
                sigma = (1.0 - step) ** self.st.hsd.expon
        self.x = self.x + step * dx
        self._update(step, sigs, Qs, sigz, Qz, tt, tk)

    def _update(self, step, sigs, Qs, sigz, Qz, tt, tk) -> None:
        """The new scaled s̃, z̃ = λ^{1/2} Q (I + step σ) Q' λ^{1/2}: their factors, then the
        scaling update (conelp's update_scaling)."""
        lam = self.lam
        sq = np.sqrt(lam)
        Ls = sq[:, :, None] * Qs * np.sqrt(1.0 + step * sigs)[:, None, :]
        Lz = sq[:, :, None] * Qz * np.sqrt(1.0 + step * sigz)[:, None, :]
        if not (np.all(1.0 + step * sigs > 0) and np.all(1.0 + step * sigz > 0)):
            raise SolverError(WHAT, NUMERICAL_ERROR, "left the cone")
        r = self.r @ Ls
        rti = self.rti @ Lz
        U, lam, Vt = np.linalg.svd(_tr(Lz) @ Ls)
        isq = 1.0 / np.sqrt(lam)
        self.r = (r @ _tr(Vt)) * isq[:, None, :]
        self.rti = (rti @ U) * isq[:, None, :]
        self.lam = lam
        self.dg *= np.sqrt(1.0 - step * tk) / np.sqrt(1.0 - step * tt)
        self.dgi = 1.0 / self.dg
        self.lt *= np.sqrt(1.0 - step * tt) * np.sqrt(1.0 - step * tk)
        L = lam[:, :, None] * np.eye(self.s)
        self.sv = self.r @ L @ _tr(self.r)                  # Wᵀ diag(λ)
        self.z = self.rti @ L @ _tr(self.rti)               # W⁻¹ diag(λ)
        self.kappa, self.tau = self.lt / self.dgi, self.lt * self.dgi
        self.gap = (float(np.sqrt((lam * lam).sum())) / self.tau) ** 2

"""The best γ any periodic controller of the same order and schedule can reach (METHOD §10).

Every observer-based controller is a periodic controller of order N_d, so the convex SDP of
METHOD §10 (the linearising change of variables of Scherer, Gahinet & Chilali, in periodic
form) bounds Algorithm 1 from below: γ(Algorithm 1) >= γ*, and their ratio is the design's
optimality gap. The optimal controller is recovered from the SDP solution and its closed loop
is checked with the lifted H∞ norm.

Valid when z does not depend on the estimation error (E12 = 0: the ``state`` and ``output``
presets); otherwise :class:`BoundNotApplicable` is raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MrDesignError
from .lifting import lifted_norm
from .lmi import INIT_MARGIN, SolveInfo, _scalar, _solve_with_remedies, _sym
from .periodic import DesignPlant, monodromy, spectral_radius


class BoundNotApplicable(MrDesignError):
    """The bound needs E12 = 0 (z independent of the estimation error)."""

    exit_code = 2


@dataclass(frozen=True)
class Controller:
    """x_c(k+1) = Ac_k x_c + Bc_k y(k),  u(k) = Cc_k x_c + Dc_k y(k)."""

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray


@dataclass(frozen=True)
class BoundResult:
    gamma: float                 # γ* of the SDP
    direct: bool                 # controllers with a direct term allowed
    controller: Controller
    lifted_hinf_norm: float      # of the reconstructed controller's closed loop
    rho_closed_loop: float
    info: SolveInfo

    @property
    def relative_difference(self) -> float:
        return abs(self.lifted_hinf_norm - self.gamma) / self.gamma

    def to_dict(self) -> dict:
        fin = (lambda x: float(x) if np.isfinite(x) else None)
        return {"gamma_bound": self.gamma, "direct": self.direct,
                "controller_lifted_hinf_norm": fin(self.lifted_hinf_norm),
                "relative_difference": fin(self.relative_difference),
                "rho_closed_loop": self.rho_closed_loop, "solver_status": self.info.status}


def _plant_data(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray):
    N_d = plant.N_d
    if np.any(E1k[:, :, N_d:] != 0):
        raise BoundNotApplicable("the optimality bound needs z independent of the estimation "
                                 "error (E12 = 0); this evaluation uses e, so no bound is "
                                 "computed")
    M = plant.M
    B1 = np.concatenate([plant.B2k, np.zeros((M, N_d, plant.q2))], axis=2)
    D21 = np.concatenate([np.zeros((M, plant.q, plant.m2)), plant.Dk], axis=2)
    return plant.Ak, plant.Bk, B1, plant.Ck, D21, E1k[:, :, :N_d], E2k


def controller_closed_loop(plant: DesignPlant, E1k, E2k, c: Controller):
    """(A, B, C, D) per k of the plant with a general periodic controller, on [x; x_c]."""
    A, B, B1, C, D21, C1, D11 = _plant_data(plant, E1k, E2k)
    top = np.concatenate([A + B @ c.Dc @ C, B @ c.Cc], axis=2)
    bot = np.concatenate([c.Bc @ C, c.Ac], axis=2)
    Acl = np.concatenate([top, bot], axis=1)
    Bcl = np.concatenate([B1 + B @ c.Dc @ D21, c.Bc @ D21], axis=1)
    Ccl = np.concatenate([C1, np.zeros_like(C1)], axis=2)
    return Acl, Bcl, Ccl, D11


def bound(plant: DesignPlant, E1k: np.ndarray, E2k: np.ndarray, direct: bool = False,
          backend: str = "clarabel") -> BoundResult:
    """Solve the METHOD §10 SDP, recover the controller and check it by the lifted norm.

    The SDP is solved in balanced plant coordinates (:mod:`mrdesign.scaling`); the controller
    maps y to u, so it is the same for the original plant."""
    from .scaling import plant_scaling, scale_plant

    plant, E1k = scale_plant(plant, E1k, plant_scaling(plant, E1k))
    A, B, B1, C, D21, C1, D11 = _plant_data(plant, E1k, E2k)
    M, N, m, q = plant.M, plant.N_d, plant.m, plant.q
    nd, p = B1.shape[2], C1.shape[1]
    I = np.eye(N)

    def build(be):
        X = [be.sym_var(N) for _ in range(M)]
        Y = [be.sym_var(N) for _ in range(M)]
        Ah = [be.var((N, N)) for _ in range(M)]
        Bh = [be.var((N, q)) for _ in range(M)]
        Ch = [be.var((m, N)) for _ in range(M)]
        Dh = [be.var((m, q)) for _ in range(M)] if direct else None
        g = be.scalar_var()
        for k in range(M):
            j = (k + 1) % M
            AX = A[k] @ X[k] + B[k] @ Ch[k]
            Ak_, B1k = A[k], B1[k]
            if direct:
                Ak_ = A[k] + B[k] @ Dh[k] @ C[k]
                B1k = B1[k] + B[k] @ Dh[k] @ D21[k]
            YA = Y[j] @ A[k] + Bh[k] @ C[k]
            YB = Y[j] @ B1[k] + Bh[k] @ D21[k]
            XC = X[k] @ C1[k].T
            Z = None
            blk = be.bmat([
                [X[j], I, AX, Ak_, B1k, Z],
                [I, Y[j], Ah[k], YA, YB, Z],
                [AX.T, Ah[k].T, X[k], I, Z, XC],
                [Ak_.T if direct else A[k].T, YA.T, I, Y[k], Z, C1[k].T],
                [B1k.T if direct else B1[k].T, YB.T, Z, Z, g * np.eye(nd), D11[k].T],
                [Z, Z, XC.T, C1[k], D11[k], g * np.eye(p)],
            ])
            be.psd(blk, INIT_MARGIN)
        be.minimize(g)
        return X, Y, Ah, Bh, Ch, Dh, g

    be, (X, Y, Ah, Bh, Ch, Dh, g), info = _solve_with_remedies(
        build, backend, {}, "optimality bound SDP (METHOD §10)", allow_inaccurate=True)
    Xv = [_sym(be.value(x)) for x in X]
    Yv = [_sym(be.value(y)) for y in Y]
    Ac, Bc = np.zeros((M, N, N)), np.zeros((M, N, q))
    Cc, Dc = np.zeros((M, m, N)), np.zeros((M, m, q))
    for k in range(M):
        j = (k + 1) % M
        Nj = I - Yv[j] @ Xv[j]          # N_k = I - Y_k X_k, M_k = I
        D = be.value(Dh[k]) if direct else np.zeros((m, q))
        Cc[k] = be.value(Ch[k]) - D @ C[k] @ Xv[k]
        Bc[k] = np.linalg.solve(Nj, be.value(Bh[k]) - Yv[j] @ B[k] @ D)
        rhs = (be.value(Ah[k]) - Nj @ Bc[k] @ C[k] @ Xv[k] - Yv[j] @ B[k] @ Cc[k]
               - Yv[j] @ (A[k] + B[k] @ D @ C[k]) @ Xv[k])
        Ac[k] = np.linalg.solve(Nj, rhs)
        Dc[k] = D
    ctrl = Controller(Ac, Bc, Cc, Dc)
    Acl, Bcl, Ccl, Dcl = controller_closed_loop(plant, E1k, E2k, ctrl)
    rho = spectral_radius(monodromy(Acl))
    nu = lifted_norm(Acl, Bcl, Ccl, Dcl)
    return BoundResult(gamma=_scalar(be, g), direct=direct, controller=ctrl,
                       lifted_hinf_norm=nu, rho_closed_loop=rho, info=info)


#: the reconstructed controller must reach the SDP's γ* within this (relative)
BOUND_RTOL = 1e-3


def bound_summary(plant: DesignPlant, E1k, E2k, gamma: float | None = None,
                  direct: bool = False, backend: str = "clarabel") -> tuple[dict, BoundResult | None]:
    """The bound as plain data for reports: γ*, its check, and the gap γ/γ* when γ is given.

    Never raises for a bound that does not apply or cannot be trusted; says so instead.
    """
    from .errors import SolverError

    try:
        r = bound(plant, E1k, E2k, direct=direct, backend=backend)
    except BoundNotApplicable as exc:
        return {"applicable": False, "reason": str(exc), "gamma_bound": None, "gap": None}, None
    except SolverError as exc:
        return {"applicable": True, "reliable": False, "reason": str(exc),
                "gamma_bound": None, "gap": None}, None
    reliable = r.info.status == "optimal" and r.relative_difference <= BOUND_RTOL
    doc = {"applicable": True, **r.to_dict(), "reliable": reliable, "rtol": BOUND_RTOL}
    if not reliable:
        doc["reason"] = (f"SDP status {r.info.status}; the recovered controller reaches "
                         f"{r.lifted_hinf_norm:.6g} against γ* = {r.gamma:.6g}")
    if not reliable:
        doc["gamma_bound"] = None
        doc["gamma_bound_unreliable"] = r.gamma
    return with_gap(doc, gamma), r


def with_gap(doc: dict, gamma: float | None) -> dict:
    """The bound document of :func:`bound_summary` with its gap γ/γ* for this γ (None when γ
    is None or the bound is not usable)."""
    gb = doc.get("gamma_bound")
    doc["gap"] = gamma / gb if (gamma is not None and gb is not None) else None
    return doc

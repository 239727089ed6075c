"""The M-periodic design plant (docs/method.md §2), evaluation matrices and closed loop (§3).

All periodic quantities are stacks of shape (M, ·, ·): ``Ak[k]`` is A_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrdesign.spec.schedule import Schedule


@dataclass(frozen=True)
class DesignPlant:
    """x(k+1) = A_k x + B_k u + B2_k dv,  y = C_k x + D_k dw  (state dimension N_d)."""

    Ak: np.ndarray   # (M, N_d, N_d)
    Bk: np.ndarray   # (M, N_d, m)
    B2k: np.ndarray  # (M, N_d, m2)
    Ck: np.ndarray   # (M, q, N_d)
    Dk: np.ndarray   # (M, q, q2)
    S: np.ndarray    # (M, q)
    T: np.ndarray    # (M, m)
    n: int           # states of the physical plant (the first n of the N_d)

    @property
    def M(self) -> int:
        return self.Ak.shape[0]

    @property
    def N_d(self) -> int:
        return self.Ak.shape[1]

    @property
    def m(self) -> int:
        return self.Bk.shape[2]

    @property
    def q(self) -> int:
        return self.Ck.shape[1]

    @property
    def m2(self) -> int:
        return self.B2k.shape[2]

    @property
    def q2(self) -> int:
        return self.Dk.shape[2]

    @property
    def n_d(self) -> int:
        """Disturbance dimension m2 + q2."""
        return self.m2 + self.q2


def design_plant(A, B, B2, C, D, schedule: Schedule, input_model: str = "zero") -> DesignPlant:
    """Build the periodic design plant of docs/method.md §2 for the ``zero`` or ``hold`` input model."""
    A, B, B2, C, D = (np.asarray(X, dtype=float) for X in (A, B, B2, C, D))
    M = schedule.M
    n, m = B.shape
    S, T = schedule.S, schedule.T
    Sd = np.stack([np.diag(s) for s in S])          # (M, q, q)
    Td = np.stack([np.diag(t) for t in T])          # (M, m, m)
    Ck_x = Sd @ C                                   # S_k C
    Dk = Sd @ D
    if input_model == "zero":
        Ak = np.broadcast_to(A, (M, n, n)).copy()
        Bk = B @ Td
        B2k = np.broadcast_to(B2, (M,) + B2.shape).copy()
        Ck = Ck_x
    elif input_model == "hold":
        N_d = n + m
        Im = np.eye(m)
        Ak = np.zeros((M, N_d, N_d))
        Ak[:, :n, :n] = A
        Ak[:, :n, n:] = B @ (Im - Td)
        Ak[:, n:, n:] = Im - Td
        Bk = np.concatenate([B @ Td, Td], axis=1)
        B2k = np.zeros((M, N_d, B2.shape[1]))
        B2k[:, :n, :] = B2
        Ck = np.concatenate([Ck_x, np.zeros((M, C.shape[0], m))], axis=2)
    else:
        raise ValueError(f"unknown input model {input_model!r}")
    return DesignPlant(Ak=Ak, Bk=Bk, B2k=B2k, Ck=Ck, Dk=Dk, S=S.copy(), T=T.copy(), n=n)


def evaluation_matrices(plant: DesignPlant, preset: str | None = None, E1=None, E2=None):
    """E1k (M, p, 2N_d) and E2k (M, p, m2+q2) for a preset (``state``, ``output``) or matrices.

    ``state``: z = x (the physical plant state; with the hold model the remembered input is not
    part of z). ``output``: z = y, E1_k = [C_k, 0], E2_k = [0, D_k]. User E1/E2 may be one matrix
    or an (M, p, ·) stack; E2 None means zero.
    """
    M, N_d, n = plant.M, plant.N_d, plant.n
    if preset == "state":
        E1 = np.zeros((n, 2 * N_d))
        E1[:, :n] = np.eye(n)
        E1k = np.broadcast_to(E1, (M, n, 2 * N_d)).copy()
        E2k = np.zeros((M, n, plant.n_d))
    elif preset == "output":
        q = plant.q
        E1k = np.concatenate([plant.Ck, np.zeros((M, q, N_d))], axis=2)
        E2k = np.concatenate([np.zeros((M, q, plant.m2)), plant.Dk], axis=2)
    elif preset is None:
        E1 = np.asarray(E1, dtype=float)
        E1k = np.broadcast_to(E1, (M,) + E1.shape[-2:]).copy() if E1.ndim == 2 else E1.copy()
        p = E1k.shape[1]
        if E2 is None:
            E2k = np.zeros((M, p, plant.n_d))
        else:
            E2 = np.asarray(E2, dtype=float)
            E2k = np.broadcast_to(E2, (M,) + E2.shape[-2:]).copy() if E2.ndim == 2 else E2.copy()
    else:
        raise ValueError(f"unknown evaluation preset {preset!r}")
    return E1k, E2k


def closed_loop(plant: DesignPlant, F: np.ndarray, L: np.ndarray):
    """Acl_k (M, 2N_d, 2N_d) and Bcl_k (M, 2N_d, m2+q2) of docs/method.md §3 on [x; e]."""
    Ak, Bk, B2k, Ck, Dk = plant.Ak, plant.Bk, plant.B2k, plant.Ck, plant.Dk
    M, N_d = plant.M, plant.N_d
    BF = Bk @ F
    LC = L @ Ck
    Acl = np.zeros((M, 2 * N_d, 2 * N_d))
    Acl[:, :N_d, :N_d] = Ak - BF
    Acl[:, :N_d, N_d:] = BF
    Acl[:, N_d:, N_d:] = Ak - LC
    Bcl = np.zeros((M, 2 * N_d, plant.n_d))
    Bcl[:, :N_d, :plant.m2] = B2k
    Bcl[:, N_d:, :plant.m2] = B2k
    Bcl[:, N_d:, plant.m2:] = -L @ Dk
    return Acl, Bcl


def monodromy(Ak: np.ndarray) -> np.ndarray:
    """Φ = A_{M-1} ⋯ A_1 A_0."""
    Phi = np.eye(Ak.shape[1])
    for A in Ak:
        Phi = A @ Phi
    return Phi


def spectral_radius(X: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(X)))) if X.size else 0.0


def plant_from_spec(spec) -> tuple[DesignPlant, Schedule, np.ndarray, np.ndarray]:
    """The design plant, schedule and evaluation matrices E1k, E2k of a validated spec."""
    schedule = Schedule.from_channels(spec.sensors, spec.actuators)
    plant = design_plant(spec.A, spec.B, spec.B2, spec.C, spec.D, schedule, spec.input_model)
    ev = spec.evaluation
    E1k, E2k = evaluation_matrices(plant, ev.preset, ev.E1, ev.E2)
    return plant, schedule, E1k, E2k

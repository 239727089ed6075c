"""A periodic closed loop as one value: x(k+1) = Acl_k x(k) + Bcl_k d(k), z(k) = E1_k x(k) +
E2_k d(k), k mod M (docs/method.md §5). What the analysis LMI (Theorem 5.1), its certificate
and the exact norm are computed of."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Loop:
    """The closed loop's matrices, each stacked over k = 0..M-1: Acl (M, N, N), Bcl (M, N, n_d),
    E1k (M, p, N), E2k (M, p, n_d)."""

    Acl: np.ndarray
    Bcl: np.ndarray
    E1k: np.ndarray
    E2k: np.ndarray

    @property
    def M(self) -> int:
        """The period."""
        return self.Acl.shape[0]

    @property
    def N(self) -> int:
        """Loop states."""
        return self.Acl.shape[1]

    @property
    def nd(self) -> int:
        """Disturbance inputs (process and measurement noise)."""
        return self.Bcl.shape[2]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Acl, Bcl, E1k, E2k)."""
        return self.Acl, self.Bcl, self.E1k, self.E2k

    def congruent(self, T: np.ndarray, Ti: np.ndarray) -> "Loop":
        """The same loop in the coordinates ξ_k = T_k⁻¹ x_k: T_{k+1}⁻¹Acl_kT_k, T_{k+1}⁻¹Bcl_k,
        E1_kT_k, E2_k (``Ti`` = T⁻¹ per step)."""
        nxt = (np.arange(self.M) + 1) % self.M
        return Loop(Ti[nxt] @ self.Acl @ T, Ti[nxt] @ self.Bcl, self.E1k @ T, self.E2k)

    def repeated(self, r: int) -> "Loop":
        """The same loop seen with period r·M."""
        return Loop(*(np.concatenate([X] * r) for X in self.arrays()))

"""An RMP is a desired acceleration f with a Riemannian metric A (paper, Eq. 6).

Pullback through a task map x = phi(q) with Jacobian J (ARCHITECTURE.md):

    pull(f, A) = (J^+ f, J^T A J)      for A = I (the paper's case), and in general
    pull(f, A) = ((J^T A J)^+ J^T A (f - Jdot qdot), J^T A J)

Resolve several pulled RMPs into one joint acceleration:

    qdd = (sum_i J_i^T A_i J_i)^+ sum_i J_i^T A_i (f_i - Jdot_i qdot)

`Rmp` keeps the natural form as well (M = J^T A J, h = J^T A (f - Jdot qdot)), so
a resolve never divides by a rank-deficient metric twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PINV_RCOND = 1e-9


@dataclass(frozen=True)
class Rmp:
    """(f, A) in some space. A pulled-back RMP keeps its natural form h = J^T A (f - Jdot qdot)
    and computes f = A^+ h only when asked (`acceleration`), so resolving never needs it."""

    f: np.ndarray | None
    A: np.ndarray
    h: np.ndarray | None = None
    name: str = ""

    @property
    def natural(self) -> np.ndarray:
        return self.A @ self.f if self.h is None else self.h

    @property
    def acceleration(self) -> np.ndarray:
        return self.f if self.f is not None else np.linalg.pinv(self.A, rcond=PINV_RCOND, hermitian=True) @ self.h

    @property
    def inactive(self) -> bool:
        return not np.any(self.A)


def pullback(rmp: Rmp, J: np.ndarray, Jdot_qdot: np.ndarray | None = None) -> Rmp:
    """The RMP in the domain of a task map with Jacobian J (m x n) and curvature term Jdot qdot (m)."""
    J = np.atleast_2d(J)
    f = rmp.acceleration if Jdot_qdot is None else rmp.acceleration - Jdot_qdot
    JT_A = J.T @ rmp.A
    return Rmp(None, JT_A @ J, JT_A @ f, rmp.name)


def resolve(rmps: list[Rmp]) -> np.ndarray:
    """qdd = (sum M_i)^+ sum h_i for RMPs already pulled back to the joint space."""
    if not rmps:
        raise ValueError("resolve needs at least one RMP")
    M = sum(r.A for r in rmps)
    h = sum(r.natural for r in rmps)
    return np.linalg.pinv(M, rcond=PINV_RCOND, hermitian=True) @ h

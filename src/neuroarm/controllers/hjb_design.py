"""Gain design of the H-J-B optimal computed-torque controller (Kim & Lewis 2000, Theorem 1).

From the weighting matrices of the cost (21)-(22)

    L(z, u) = 1/2 z^T Q z + 1/2 u^T R u,   z = [e, r],   Q = [[Q11, Q12], [Q12^T, Q22]]

Theorem 1 gives, for ``Q > 0``, ``R^-1 = Q22`` and ``Q12 + Q12^T < 0``,

    K = -1/2 (Q12 + Q12^T)                        (31)
    Lam^T K + K Lam = Q11                         (32)

so that ``V = 1/2 z^T blkdiag(K, M(q)) z`` solves the H-J-B equation and ``u* = -R^-1 r``
(29).  The Riccati residual vanishes only for a symmetric ``Q12`` (off-diagonal block
``(Q12 - Q12^T)/2`` otherwise), so a non-symmetric ``Q12`` is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neuroarm.errors import DesignError

_SYM_TOL = 1e-12


@dataclass(frozen=True)
class HJBDesign:
    """Result of :func:`hjb_design`.

    Attributes
    ----------
    Q11, Q12, Q22 : (n, n) weights on ``e e``, ``e r`` and ``r r``.
    Q : (2n, 2n) the assembled state weight ``[[Q11, Q12], [Q12^T, Q22]]``.
    K : (n, n) the ``e``-block of the Riccati solution ``P = blkdiag(K, M)`` (31).
    Lam : (n, n) critic gain of ``r = de + Lam e``, the symmetric solution of (32).
    R : (n, n) control weight, ``R = Q22^-1``; ``Rinv = Q22`` is the gain on ``r``.
    lyapunov_residual : max abs of ``Lam^T K + K Lam - Q11``.
    condition_33 : whether the sufficient condition (33)
        ``lambda_min(Q22) > ||Q12||^2 / lambda_min(Q11)`` holds.
    eig_Q, eig_K, eig_Lam : eigenvalues (ascending).
    """

    Q11: np.ndarray
    Q12: np.ndarray
    Q22: np.ndarray
    Q: np.ndarray
    K: np.ndarray
    Lam: np.ndarray
    R: np.ndarray
    Rinv: np.ndarray
    lyapunov_residual: float
    condition_33: bool
    eig_Q: np.ndarray
    eig_K: np.ndarray
    eig_Lam: np.ndarray

    @property
    def lambda_min_Q(self) -> float:
        """Smallest eigenvalue of Q (the decay rate of Theorem 2 and the bound (54))."""
        return float(self.eig_Q[0])


def as_matrix(value, n: int, name: str) -> np.ndarray:
    """A weight given as a scalar (times I), a length-n diagonal or an n x n matrix.

    Raises
    ------
    DesignError
        For any other shape or a non-finite entry.
    """
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = float(a) * np.eye(n)
    elif a.ndim == 1 and a.shape == (n,):
        a = np.diag(a)
    elif a.shape != (n, n):
        raise DesignError(f"{name} must be a scalar, {n} diagonal entries or an {n}x{n} matrix; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{name} must be finite; got {a.tolist()}")
    return a


def _require_symmetric(a: np.ndarray, name: str, why: str) -> None:
    asym = float(np.max(np.abs(a - a.T)))
    if asym > _SYM_TOL * max(1.0, float(np.max(np.abs(a)))):
        raise DesignError(f"{name} must be symmetric ({why}); max |{name} - {name}^T| = {asym:.3g}")


def hjb_design(Q11, Q12, Q22, n: int | None = None) -> HJBDesign:
    """Theorem 1 (30)-(32): weights ``Q11, Q12, Q22`` -> ``K, Lam, R``.

    Parameters
    ----------
    Q11, Q12, Q22 : float, (n,) or (n, n) array_like
        Blocks of Q; a scalar means that multiple of the identity, a vector a diagonal.
    n : int, optional
        Number of joints when every block is a scalar (default 2).

    Returns
    -------
    HJBDesign

    Raises
    ------
    DesignError
        If ``Q11`` or ``Q22`` is not symmetric, ``Q12`` is not symmetric (Theorem 1 then
        leaves the Riccati residual ``(Q12 - Q12^T)/2``), ``K = -Q12`` is not positive
        definite (30), or ``Q`` is not positive definite; the message names the condition and
        the offending eigenvalue.
    """
    if n is None:
        shapes = [np.shape(v) for v in (Q11, Q12, Q22) if np.ndim(v) > 0]
        n = shapes[0][0] if shapes else 2
    Q11 = as_matrix(Q11, n, "Q11")
    Q12 = as_matrix(Q12, n, "Q12")
    Q22 = as_matrix(Q22, n, "Q22")
    _require_symmetric(Q11, "Q11", "a diagonal block of Q = Q^T")
    _require_symmetric(Q22, "Q22", "a diagonal block of Q = Q^T, and R^-1 = Q22")
    _require_symmetric(Q12, "Q12", "Theorem 1: otherwise the Riccati equation (28) keeps the off-diagonal "
                                   "residual (Q12 - Q12^T)/2 and V is not the value function")
    Q = np.block([[Q11, Q12], [Q12.T, Q22]])
    Q = 0.5 * (Q + Q.T)
    eig_Q = np.linalg.eigvalsh(Q)
    if eig_Q[0] <= 0:
        raise DesignError(f"Q = [[Q11, Q12], [Q12^T, Q22]] must be positive definite (30); "
                          f"smallest eigenvalue {eig_Q[0]:.6g}")
    K = -0.5 * (Q12 + Q12.T)  # (31)
    eig_K = np.linalg.eigvalsh(K)
    if eig_K[0] <= 0:
        raise DesignError(f"K = -(Q12 + Q12^T)/2 must be positive definite (30: Q12 + Q12^T < 0); "
                          f"smallest eigenvalue of K {eig_K[0]:.6g}")
    # (32): scipy solves A X + X A^H = B; with A = K symmetric this is K Lam + Lam K = Q11, whose
    # unique solution is symmetric, so Lam^T K + K Lam = Q11.
    import scipy.linalg  # imported here: the command line starts without scipy

    Lam = scipy.linalg.solve_continuous_lyapunov(K, Q11)
    Lam = 0.5 * (Lam + Lam.T)
    residual = float(np.max(np.abs(Lam.T @ K + K @ Lam - Q11)))
    eig_Lam = np.linalg.eigvalsh(Lam)
    eig_Q11 = np.linalg.eigvalsh(Q11)
    eig_Q22 = np.linalg.eigvalsh(Q22)
    norm_Q12 = float(np.linalg.norm(Q12, 2))
    cond33 = bool(eig_Q11[0] > 0 and eig_Q22[0] > norm_Q12 ** 2 / eig_Q11[0])
    return HJBDesign(Q11=Q11, Q12=Q12, Q22=Q22, Q=Q, K=K, Lam=Lam, R=np.linalg.inv(Q22), Rinv=Q22.copy(),
                     lyapunov_residual=residual, condition_33=cond33, eig_Q=eig_Q, eig_K=eig_K,
                     eig_Lam=eig_Lam)

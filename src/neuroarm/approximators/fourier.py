"""Truncated Fourier series in time, the basis of function-approximation-technique (FAT)
adaptive control (Huang, Wu & Ting 2006; painter-2dof spec section 6.3).

Every entry of an unknown time-varying matrix is written ``w^T z(t)`` with the common basis

    z(t) = [1, cos(w_n t), sin(w_n t), ..., cos(k w_n t), sin(k w_n t)]^T,   beta = 2 k + 1.

The unnormalised form is used; normalisation constants are absorbed into the adaptation gains.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel
from neuroarm.config import StrictModel


@kernel
def fourier_term(m, omega, t):
    """Harmonic ``m`` of the basis as the pair ``(cos(m omega t), sin(m omega t))``.

    ``m = 0`` gives ``(1, 0)``: the constant term ``z_0 = 1`` (the sine is not a basis entry).
    Entries of ``z``: ``z_0 = 1``, ``z_{2m-1} = cos(m omega t)``, ``z_{2m} = sin(m omega t)``.
    """
    if m == 0:
        return 1.0, 0.0
    a = m * omega * t
    return math.cos(a), math.sin(a)


class FourierBasis(StrictModel):
    """Fourier basis with ``k`` harmonics of the base frequency ``omega_n`` (rad/s).

    Parameters
    ----------
    k : int
        Number of harmonics (>= 0); the basis has ``beta = 2 k + 1`` entries.
    omega_n : float
        Base angular frequency ``2 pi f_n``, rad/s.
    """

    k: int = Field(default=1, ge=0)
    omega_n: float = Field(default=1.0, gt=0)

    @property
    def size(self) -> int:
        """``beta = 2 k + 1``."""
        return 2 * self.k + 1

    def z(self, t) -> np.ndarray:
        """Basis vector(s): shape (beta,) for scalar ``t``, (N, beta) for an array of times."""
        ts = np.asarray(t, dtype=float)
        out = np.empty(ts.shape + (self.size,))
        out[..., 0] = 1.0
        for m in range(1, self.k + 1):
            out[..., 2 * m - 1] = np.cos(m * self.omega_n * ts)
            out[..., 2 * m] = np.sin(m * self.omega_n * ts)
        return out

    def matrix_basis(self, t, n: int) -> np.ndarray:
        """``Z = I_n (x) z(t)``, shape (n beta, n): block diagonal with ``z`` in every block."""
        return np.kron(np.eye(n), self.z(t)[:, None])

    def fit(self, t: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Least-squares weights ``w`` (beta,) with ``w^T z(t_i) ~ f_i`` (for inspection and tests)."""
        zz = self.z(np.asarray(t, dtype=float))
        w, *_ = np.linalg.lstsq(zz, np.asarray(f, dtype=float), rcond=None)
        return w

    def evaluate(self, w: np.ndarray, t) -> np.ndarray:
        """``w^T z(t)`` for weights of shape (beta,) or (beta, m)."""
        return self.z(t) @ np.asarray(w, dtype=float)

"""Two-layer perceptron ``f_hat = W^T sigma(V^T x)`` (Lewis, Yesildirek & Liu 1996, eq. 2.5).

The numpy form here is the reference for tests and post-processing; controller kernels use the
scalar helper :func:`sigmoid_and_slope` and index the weights in the state vector directly.

Conventions: ``V`` is (n_in, n_hidden) with the last input a constant 1 carrying the hidden
thresholds (the caller appends it); ``W`` is (n_hidden, n_out); the output layer is linear with
no threshold.  ``sigmoid = "lewis"`` is the increasing logistic ``1/(1 + exp(-alpha z))``;
``"paper"`` is the painter paper's printed ``1/(1 + exp(alpha z))`` (decreasing; its slope is
``-alpha s (1 - s)``, equivalent to replacing V by -V).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel
from neuroarm.config import StrictModel

SIGMOID_SIGN = {"lewis": 1.0, "paper": -1.0}


@kernel
def sigmoid_and_slope(zeta, alpha, sign):
    """Logistic ``s = 1/(1 + exp(-sign alpha zeta))`` and its derivative ``ds/dzeta = sign alpha s (1 - s)``."""
    a = -sign * alpha * zeta
    if a > 700.0:  # exp would overflow; the limit is exact in float64
        return 0.0, 0.0
    s = 1.0 / (1.0 + math.exp(a))
    return s, sign * alpha * s * (1.0 - s)


class MLP(StrictModel):
    """Sizes and activation of a one-hidden-layer perceptron.

    Parameters
    ----------
    n_in : int
        Inputs including the trailing constant 1.
    n_hidden : int
        Hidden sigmoid units.
    n_out : int
        Linear outputs.
    sigmoid : {"lewis", "paper"}
        Activation convention (see the module notes).
    alpha : float
        Sigmoid slope parameter.
    """

    n_in: int = Field(default=11, ge=1)
    n_hidden: int = Field(default=10, ge=1)
    n_out: int = Field(default=2, ge=1)
    sigmoid: Literal["lewis", "paper"] = "lewis"
    alpha: float = Field(default=1.0, gt=0)

    @property
    def sign(self) -> float:
        return SIGMOID_SIGN[self.sigmoid]

    @property
    def n_weights(self) -> int:
        """``n_hidden n_out + n_in n_hidden`` (W first, then V)."""
        return self.n_hidden * self.n_out + self.n_in * self.n_hidden

    def sigma(self, zeta) -> np.ndarray:
        """Activation applied element-wise."""
        return 1.0 / (1.0 + np.exp(-self.sign * self.alpha * np.asarray(zeta, dtype=float)))

    def sigma_prime(self, zeta) -> np.ndarray:
        """Element-wise derivative of :meth:`sigma` (the diagonal of Lewis's sigma-hat-prime)."""
        s = self.sigma(zeta)
        return self.sign * self.alpha * s * (1.0 - s)

    def hidden(self, V: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``sigma(V^T x)``, shape (n_hidden,) for x (n_in,)."""
        return self.sigma(np.asarray(V).T @ np.asarray(x))

    def forward(self, W: np.ndarray, V: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``W^T sigma(V^T x)``, shape (n_out,)."""
        return np.asarray(W).T @ self.hidden(V, x)

    def unpack(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split a flat weight vector ``[vec_C(W), vec_C(V)]`` into ``W`` (n_hidden, n_out) and ``V`` (n_in, n_hidden)."""
        theta = np.asarray(theta, dtype=float)
        nw = self.n_hidden * self.n_out
        W = theta[..., :nw].reshape(theta.shape[:-1] + (self.n_hidden, self.n_out))
        V = theta[..., nw:nw + self.n_in * self.n_hidden].reshape(theta.shape[:-1] + (self.n_in, self.n_hidden))
        return W, V

    def initial_V(self, seed: int = 0, scale: float = 0.1) -> np.ndarray:
        """``V(0)`` i.i.d. uniform on ``[-scale, scale]``: ``numpy.random.default_rng(seed).uniform(-scale, scale, (n_in, n_hidden))``."""
        return np.random.default_rng(seed).uniform(-scale, scale, size=(self.n_in, self.n_hidden))

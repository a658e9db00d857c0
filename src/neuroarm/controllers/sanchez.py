"""Sanchez, Perez & Ricalde (2002): recurrent neural inverse-optimal tracking control.

A first-order HORNN identifier (:mod:`neuroarm.approximators.hornn`) is driven by the plant's
input; the control law cancels its known terms, feeds the reference forward and closes the loop
with a feedback ``u2`` that is optimal for a cost of Hamilton-Jacobi-Bellman type (inverse optimal
control, Krstic & Deng 1998).  Equation numbers (P-n) are the paper's, (R-n) the reconstruction's;
both as in the project's specification of the paper.

With ``x_p`` the plant state, ``x`` the network state, ``x_r`` the reference state, ``f_r`` its
derivative, ``e = x_p - x_r``, ``Omega^+ = (Omega^T Omega)^-1 Omega^T`` and
``c(W) = 1 + L_phi^2 |W|^2 |Gamma|^2``::

    alpha_r = Omega^+ (f_r - A x_r - W Gamma z(x_r) + e)                      (R-2)
    u1      = Omega^+ (-W Gamma (z(x) - z(x_p)) - (A + I)(x - x_p))            (P-14)
    u2      = -mu c(W) Omega^+ e                                                (P-24)
    u       = u1 + u2 + alpha_r                                                 (P-26)
    dx/dt   = A x + W Gamma z(x) + Omega u                                      (R-1)
    dW/dt   = e z(x)^T Gamma                                                    (P-20)

``u2`` is optimal for the cost (P-27) with ``R(e, W) = beta / (mu c(W)) Omega^T Omega`` and the
running cost ``l(e, W) = -2 beta L_f V + beta^2 L_g V R^-1 (L_g V)^T`` (P-29), where
``V = e^T e / 2 + tr(W~^T W~) / 2``, ``L_f V = e^T (A + I) e + e^T W Gamma phi_z``,
``phi_z = z(x_p) - z(x_r)`` and ``L_g V = e^T Omega``.

On the arm, ``x_p = (q1, q2, qd1, qd2)`` (or a permutation, ``state_order``), ``u = tau`` and
``Omega = [0; I2]``.  Because ``Omega Omega^+ != I`` when ``m < n``, only the velocity rows of the
error are fed back (spec section 3.11): positions are never corrected.  The printed set-up is kept
available for the scenarios that document this.

Closed-loop state: ``[q (2), qd (2), x (4), vec(W) (16, row-major)]``.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from numba import njit

from neuroarm._jit import kernel, step_kernel
from neuroarm.approximators.hornn import HORNN, P_EPS, P_FIRST, P_KIND, P_SLOPE, activation, feature
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.layout import Layout

N_X, N_U, N_L = 4, 2, 4
# cp: state order, a (1/s), gamma, Omega (4 x 2) and Omega^+ (2 x 4) row-major, mu, L_phi, |Gamma|,
# the adaptation flag, the norm (0 spectral, 1 Frobenius), then the packed HORNN block
LAYOUT = Layout(perm=N_X, a=N_X, gamma=N_L, omega=(N_X, N_U), omega_pinv=(N_U, N_X), mu=(), lphi=(), gnorm=(),
                adapt=(), norm=(), network=None)
_PERM, _A, _GAM, _OM, _OMP, _MU, _LPHI, _GNORM, _ADAPT, _NORM, _HB = LAYOUT.offsets(*LAYOUT.names)
_XOFF = 4          # network state x in the closed-loop state
_WOFF = 8          # weights, row-major W[i, k] = state[_WOFF + 4 i + k]

NATURAL_ORDER = (0, 1, 2, 3)
PRINTED_ORDER = (0, 1, 3, 2)
DEFAULT_OMEGA = ((0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0))
PRINTED_OMEGA = ((0.0, 0.0), (0.0, 0.0), (0.0, 1.0), (1.0, 0.0))   # Omega = (0001; 0010)^T as printed


def default_network() -> HORNN:
    """The paper's identifier: n = L = 4, tanh(0.45 x), A = -150 I, Gamma = 0.5 I, Omega = [0; I2]."""
    return HORNN(n_states=4, activation="tanh", slope=0.45, a=150.0, gamma=0.5, omega=DEFAULT_OMEGA)


# ---------------------------------------------------------------------- compiled helpers
@njit(cache=False)
def spectral_norm_sq(w00, w01, w02, w03, w10, w11, w12, w13, w20, w21, w22, w23, w30, w31, w32, w33):
    """Largest eigenvalue ``lambda_1`` of ``B = W W^T`` for a 4 x 4 ``W`` given row by row (= |W|_2^2).

    Newton's method on ``p(lam) = det(lam I - B)`` from above, ``lam <- lam - 1 / tr((lam I - B)^-1)``,
    started at ``min(tr B, |B|_F) >= lambda_1``.  With every root real, the step never passes ``lambda_1``; the
    trace of the inverse comes from a Cholesky factor of ``lam I - B`` (positive definite above
    ``lambda_1``), which is backward stable, so even a repeated largest eigenvalue is found to
    rounding accuracy (convergence is then linear, at rate 1 - 1/multiplicity).  Scalar arguments
    and plain ``njit``: not copied into the engine's numba IR (it is long), left to LLVM to inline.
    """
    b00 = w00 * w00 + w01 * w01 + w02 * w02 + w03 * w03
    b11 = w10 * w10 + w11 * w11 + w12 * w12 + w13 * w13
    b22 = w20 * w20 + w21 * w21 + w22 * w22 + w23 * w23
    b33 = w30 * w30 + w31 * w31 + w32 * w32 + w33 * w33
    b01 = w00 * w10 + w01 * w11 + w02 * w12 + w03 * w13
    b02 = w00 * w20 + w01 * w21 + w02 * w22 + w03 * w23
    b03 = w00 * w30 + w01 * w31 + w02 * w32 + w03 * w33
    b12 = w10 * w20 + w11 * w21 + w12 * w22 + w13 * w23
    b13 = w10 * w30 + w11 * w31 + w12 * w32 + w13 * w33
    b23 = w20 * w30 + w21 * w31 + w22 * w32 + w23 * w33
    lam = b00 + b11 + b22 + b33
    if lam <= 0.0:
        return 0.0
    # |B|_F >= lambda_1 as well, and much closer when W is nearly rank one (as learnt weights are)
    fro = math.sqrt(b00 * b00 + b11 * b11 + b22 * b22 + b33 * b33
                    + 2.0 * (b01 * b01 + b02 * b02 + b03 * b03 + b12 * b12 + b13 * b13 + b23 * b23))
    lam = min(lam, fro)
    for _ in range(400):
        # Cholesky factor L of M = lam I - B; a non-positive pivot means lam is at lambda_1 to rounding
        d0 = lam - b00
        if d0 <= 0.0:
            break
        l00 = math.sqrt(d0)
        l10 = -b01 / l00
        l20 = -b02 / l00
        l30 = -b03 / l00
        d1 = lam - b11 - l10 * l10
        if d1 <= 0.0:
            break
        l11 = math.sqrt(d1)
        l21 = (-b12 - l20 * l10) / l11
        l31 = (-b13 - l30 * l10) / l11
        d2 = lam - b22 - l20 * l20 - l21 * l21
        if d2 <= 0.0:
            break
        l22 = math.sqrt(d2)
        l32 = (-b23 - l30 * l20 - l31 * l21) / l22
        d3 = lam - b33 - l30 * l30 - l31 * l31 - l32 * l32
        if d3 <= 0.0:
            break
        l33 = math.sqrt(d3)
        # tr(M^-1) = |L^-1|_F^2
        x00 = 1.0 / l00
        x11 = 1.0 / l11
        x22 = 1.0 / l22
        x33 = 1.0 / l33
        x10 = -(l10 * x00) * x11
        x21 = -(l21 * x11) * x22
        x20 = -(l20 * x00 + l21 * x10) * x22
        x32 = -(l32 * x22) * x33
        x31 = -(l31 * x11 + l32 * x21) * x33
        x30 = -(l30 * x00 + l31 * x10 + l32 * x20) * x33
        tr = (x00 * x00 + x11 * x11 + x22 * x22 + x33 * x33 + x10 * x10 + x21 * x21 + x20 * x20
              + x32 * x32 + x31 * x31 + x30 * x30)
        step = 1.0 / tr
        lam -= step
        if step <= 1e-15 * lam:  # within a few units in the last place
            break
    return lam


@kernel
def weight_norm_sq(cp, x):
    """``|W|^2`` of the weights in the state: induced 2-norm (default) or Frobenius."""
    if cp[_NORM] == 0.0:
        o = _WOFF
        return spectral_norm_sq(x[o], x[o + 1], x[o + 2], x[o + 3], x[o + 4], x[o + 5], x[o + 6], x[o + 7],
                                x[o + 8], x[o + 9], x[o + 10], x[o + 11], x[o + 12], x[o + 13], x[o + 14],
                                x[o + 15])
    s = 0.0
    for i in range(16):
        v = x[_WOFF + i]
        s += v * v
    return s


@step_kernel
def sanchez_step(cp, t, x, ref, tau, dx):
    """Control law (P-26), identifier (R-1) and learning law (P-20) for the two-link arm.

    ``x = [q1, q2, qd1, qd2, x_net (4), W (16)]``; ``ref = [q_r, qd_r, qdd_r]``.  Row ``i`` of the
    network and of ``e`` is entry ``state_order[i]`` of ``(q1, q2, qd1, qd2)``; the reference
    derivative of entry ``j`` is ``ref[2 + j]``.
    """
    if cp[_HB + P_FIRST] != 0.0:
        kind = int(cp[_HB + P_KIND])
        sl = cp[_HB + P_SLOPE]
        ep = cp[_HB + P_EPS]
        p0, p1, p2, p3 = int(cp[_PERM]), int(cp[_PERM + 1]), int(cp[_PERM + 2]), int(cp[_PERM + 3])
        zx0 = activation(kind, sl, ep, x[_XOFF])
        zx1 = activation(kind, sl, ep, x[_XOFF + 1])
        zx2 = activation(kind, sl, ep, x[_XOFF + 2])
        zx3 = activation(kind, sl, ep, x[_XOFF + 3])
        zp0 = activation(kind, sl, ep, x[p0])
        zp1 = activation(kind, sl, ep, x[p1])
        zp2 = activation(kind, sl, ep, x[p2])
        zp3 = activation(kind, sl, ep, x[p3])
        zr0 = activation(kind, sl, ep, ref[p0])
        zr1 = activation(kind, sl, ep, ref[p1])
        zr2 = activation(kind, sl, ep, ref[p2])
        zr3 = activation(kind, sl, ep, ref[p3])
    else:
        zx0 = feature(cp, _HB, 0, x, _XOFF, -1)
        zx1 = feature(cp, _HB, 1, x, _XOFF, -1)
        zx2 = feature(cp, _HB, 2, x, _XOFF, -1)
        zx3 = feature(cp, _HB, 3, x, _XOFF, -1)
        zp0 = feature(cp, _HB, 0, x, 0, _PERM)
        zp1 = feature(cp, _HB, 1, x, 0, _PERM)
        zp2 = feature(cp, _HB, 2, x, 0, _PERM)
        zp3 = feature(cp, _HB, 3, x, 0, _PERM)
        zr0 = feature(cp, _HB, 0, ref, 0, _PERM)
        zr1 = feature(cp, _HB, 1, ref, 0, _PERM)
        zr2 = feature(cp, _HB, 2, ref, 0, _PERM)
        zr3 = feature(cp, _HB, 3, ref, 0, _PERM)
    g0, g1, g2, g3 = cp[_GAM], cp[_GAM + 1], cp[_GAM + 2], cp[_GAM + 3]
    lg = cp[_LPHI] * cp[_GNORM]
    c = 1.0 + lg * lg * weight_norm_sq(cp, x)
    mu_c = cp[_MU] * c
    # combined argument of W Gamma in (P-26): z(x) - z(x_p) + z(x_r)
    y0 = g0 * (zx0 - zp0 + zr0)
    y1 = g1 * (zx1 - zp1 + zr1)
    y2 = g2 * (zx2 - zp2 + zr2)
    y3 = g3 * (zx3 - zp3 + zr3)
    u0 = 0.0
    u1 = 0.0
    for i in range(N_X):
        j = int(cp[_PERM + i])
        xp = x[j]
        xr = ref[j]
        fr = ref[2 + j]
        a = cp[_A + i]
        w = _WOFF + 4 * i
        wy = x[w] * y0 + x[w + 1] * y1 + x[w + 2] * y2 + x[w + 3] * y3
        # -(A + I)(x - x_p) = (a - 1)(x - x_p); -A x_r = a x_r
        v = -wy + (a - 1.0) * (x[_XOFF + i] - xp) + (1.0 - mu_c) * (xp - xr) + fr + a * xr
        u0 += cp[_OMP + i] * v
        u1 += cp[_OMP + 4 + i] * v
    tau[0] = u0
    tau[1] = u1
    adapt = cp[_ADAPT]
    h0 = g0 * zx0
    h1 = g1 * zx1
    h2 = g2 * zx2
    h3 = g3 * zx3
    for i in range(N_X):
        j = int(cp[_PERM + i])
        w = _WOFF + 4 * i
        dx[_XOFF + i] = (-cp[_A + i] * x[_XOFF + i] + x[w] * h0 + x[w + 1] * h1 + x[w + 2] * h2 + x[w + 3] * h3
                         + cp[_OM + 2 * i] * u0 + cp[_OM + 2 * i + 1] * u1)
        ei = adapt * (x[j] - ref[j])
        dx[w] = ei * h0
        dx[w + 1] = ei * h1
        dx[w + 2] = ei * h2
        dx[w + 3] = ei * h3


# ---------------------------------------------------------------------- numpy reference of the law
def weight_norm(W, kind: str = "spectral") -> float:
    """``|W|``: induced 2-norm (largest singular value) or Frobenius."""
    W = np.asarray(W, dtype=float)
    return float(np.linalg.norm(W, 2) if kind == "spectral" else np.linalg.norm(W))


def c_factor(W, lphi: float, gamma_norm: float, kind: str = "spectral") -> float:
    """``c(W) = 1 + L_phi^2 |W|^2 |Gamma|^2`` (section 3.9)."""
    return 1.0 + (lphi * gamma_norm * weight_norm(W, kind)) ** 2


def law_terms(net: HORNN, mu: float, x, xp, xr, fr, W, *, lphi: float | None = None,
              norm: str = "spectral") -> dict[str, np.ndarray | float]:
    """The parts of the control law (P-26) for any n, m, L (numpy reference).

    Parameters
    ----------
    net : HORNN
        Identifier (A, Gamma, Omega, z).
    mu : float
        Feedback gain of (P-24).
    x, xp, xr, fr : (n,) arrays
        Network state, plant state, reference state and its derivative ``f_r``.
    W : (n, L) array
        Current weights.

    Returns
    -------
    dict with ``e`` (n,), ``c``, ``alpha_r``, ``u1``, ``u2``, ``u`` (m,) each.
    """
    x, xp, xr, fr = (np.asarray(v, dtype=float) for v in (x, xp, xr, fr))
    W = np.asarray(W, dtype=float)
    A, G, P = net.A(), net.Gamma(), net.omega_pinv()
    lphi = net.lipschitz() if lphi is None else lphi
    e = xp - xr
    c = c_factor(W, lphi, float(np.max(np.diag(G))), norm)
    eye = np.eye(net.n_states)
    alpha_r = P @ (fr - A @ xr - W @ G @ net.features(xr) + e)
    u1 = P @ (-W @ G @ (net.features(x) - net.features(xp)) - (A + eye) @ (x - xp))
    u2 = -mu * c * (P @ e)
    return dict(e=e, c=c, alpha_r=alpha_r, u1=u1, u2=u2, u=u1 + u2 + alpha_r)


def control_weight(net: HORNN, mu: float, c: float, beta: float = 1.0) -> np.ndarray:
    """``R(e, W) = beta / (mu c(W)) Omega^T Omega`` (section 4.2), (m, m): makes u2 optimal."""
    om = net.omega_matrix()
    return beta / (mu * c) * (om.T @ om)


def lie_derivatives(net: HORNN, e, W, xp, xr) -> tuple[float, np.ndarray]:
    """``L_f V = e^T (A + I) e + e^T W Gamma phi_z`` and ``L_g V = e^T Omega`` (P-21)."""
    e = np.asarray(e, dtype=float)
    phi = net.features(xp) - net.features(xr)
    lf = float(e @ (net.A() + np.eye(net.n_states)) @ e + e @ np.asarray(W) @ net.Gamma() @ phi)
    return lf, e @ net.omega_matrix()


def running_cost(net: HORNN, mu: float, e, W, xp, xr, *, beta: float = 1.0, lphi: float | None = None,
                 norm: str = "spectral") -> float:
    """``l(e, W) = -2 beta L_f V + beta^2 L_g V R^-1 (L_g V)^T`` (P-29), section 4.3."""
    lphi = net.lipschitz() if lphi is None else lphi
    c = c_factor(W, lphi, float(np.max(np.diag(net.Gamma()))), norm)
    lf, lg = lie_derivatives(net, e, W, xp, xr)
    R = control_weight(net, mu, c, beta)
    return float(-2.0 * beta * lf + beta ** 2 * lg @ np.linalg.solve(R, lg))


def optimal_feedback(net: HORNN, mu: float, e, c: float, beta: float = 1.0) -> np.ndarray:
    """``u2* = -beta R^-1 (L_g V)^T`` (section 4.1); equals (P-24) identically (IO-1)."""
    R = control_weight(net, mu, c, beta)
    return -beta * np.linalg.solve(R, net.omega_matrix().T @ np.asarray(e, dtype=float))


# ---------------------------------------------------------------------- controller
@register_controller
class SanchezHORNN(Controller):
    """Recurrent neural inverse-optimal tracking controller (Sanchez, Perez & Ricalde 2002).

    Parameters
    ----------
    network : HORNN
        The identifier: 4 states, 4 terms, 2 inputs (the arm's torques).  Default: the paper's
        ``A = -150 I``, ``Gamma = 0.5 I``, ``z = tanh(0.45 x)``, ``Omega = [0; I2]``.
    mu : float
        Feedback gain of ``u2`` (P-24); the proof needs ``mu > 1/2``.
    beta : float
        Scale of the inverse-optimal cost (enters R and l only).
    state_order : 4 ints
        Row ``i`` of the network/error is entry ``state_order[i]`` of ``(q1, q2, qd1, qd2)``.
        (0, 1, 3, 2) with the printed Omega is the paper's literal set-up.
    lipschitz : float, optional
        ``L_phi`` in ``c(W)``; default :meth:`HORNN.lipschitz` (= k for tanh).
    weight_norm : {"spectral", "frobenius"}
        Matrix norm of W in ``c(W)``.
    adapt : bool
        False freezes the weights at their initial value (the "weights do not matter" check).
    network_init : {"plant", "zero"}
        ``x(0) = x_p(0)`` or ``x(0) = 0``.
    w0_seed, w0_scale : optional int, float
        Seeded N(0, w0_scale^2) initial weights; default W(0) = 0.
    """

    units: ClassVar[dict[str, str]] = {"type": "-", "network": "-", "mu": "per law", "beta": "per law",
        "state_order": "-", "lipschitz": "per law", "weight_norm": "-", "adapt": "-", "network_init": "-",
        "w0_seed": "-", "w0_scale": "per law"}

    type: Literal["sanchez_hornn"] = "sanchez_hornn"
    # the identifier's state and error mix rad and rad/s entries
    diagnostic_units: ClassVar[dict[str, str]] = {"norm_W": "mixed", "c_W": "1", "V_e": "mixed", "l_cost": "mixed",
                                                  "norm_x": "mixed"}
    kernel = sanchez_step
    inline_kernel = False  # a large law: called, not inlined four times (same numbers, same speed)
    norm_diagnostics = False  # norm_W is the norm c(W) uses (spectral by default), not a block norm
    network: HORNN = Field(default_factory=default_network)
    mu: float = Field(default=85.0, gt=0)
    beta: float = Field(default=1.0, gt=0)
    state_order: tuple[int, int, int, int] = NATURAL_ORDER
    lipschitz: float | None = Field(default=None, gt=0)
    weight_norm: Literal["spectral", "frobenius"] = "spectral"
    adapt: bool = True
    network_init: Literal["plant", "zero"] = "plant"
    w0_seed: int | None = None
    w0_scale: float = Field(default=1.0, ge=0)

    @model_validator(mode="after")
    def _check(self):
        net = self.network
        if net.n_states != N_X or net.n_terms != N_L or net.n_inputs != N_U:
            raise ValueError(f"the arm controller needs a network with {N_X} states, {N_L} terms and {N_U} inputs; "
                             f"got {net.n_states}, {net.n_terms}, {net.n_inputs}")
        if sorted(self.state_order) != [0, 1, 2, 3]:
            raise ValueError(f"state_order must be a permutation of 0..3; got {self.state_order}")
        return self

    # ------------------------------------------------------------------ engine interface
    def lphi(self) -> float:
        return self.network.lipschitz() if self.lipschitz is None else float(self.lipschitz)

    def n_states(self, arm) -> int:
        return N_X + N_X * N_L

    def parameters(self, arm) -> np.ndarray:
        if arm.n_dof != N_U:
            raise ValueError(f"the Sanchez controller drives a 2-joint arm; got {arm.n_dof} joints")
        net = self.network
        gam = np.diag(net.Gamma())
        return LAYOUT.pack(perm=self.state_order, a=-np.diag(net.A()), gamma=gam, omega=net.omega_matrix(),
                           omega_pinv=net.omega_pinv(), mu=self.mu, lphi=self.lphi(),
                           gnorm=float(np.max(np.abs(gam))), adapt=1.0 if self.adapt else 0.0,
                           norm=0.0 if self.weight_norm == "spectral" else 1.0, network=net.pack())

    def initial_weights(self) -> np.ndarray:
        """W(0), (4, 4)."""
        if self.w0_seed is None:
            return np.zeros((N_X, N_L))
        return self.w0_scale * np.random.default_rng(self.w0_seed).standard_normal((N_X, N_L))

    def initial_state(self, arm, q0, qd0) -> np.ndarray:
        xp0 = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])[list(self.state_order)]
        x0 = xp0 if self.network_init == "plant" else np.zeros(N_X)
        return np.concatenate([x0, self.initial_weights().ravel()])

    def state_blocks(self, arm):
        return {"x": (slice(0, N_X), (N_X,)), "W": (slice(N_X, N_X + N_X * N_L), (N_X, N_L))}

    # ------------------------------------------------------------------ analysis
    def plant_states(self, result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x_p``, ``x_r`` and ``e = x_p - x_r`` in the network's state order, each (N, 4).

        Note the sign: the paper's ``e`` is plant minus reference; ``SimResult.error`` is the
        opposite.
        """
        order = list(self.state_order)
        xp = np.column_stack([result.q, result.qd])[:, order]
        xr = np.column_stack([result.q_ref, result.qd_ref])[:, order]
        return xp, xr, xp - xr

    def weights(self, result) -> np.ndarray:
        """W(t), (N, 4, 4)."""
        return result.require_states("the network weights W(t)")[:, N_X:].reshape(-1, N_X, N_L)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        """``norm_W`` (the norm used in c), ``c_W``, ``V_e = e^T e / 2``, ``l_cost`` (P-29) and
        ``norm_x`` along the run."""
        net = self.network
        xp, xr, e = self.plant_states(result)
        W = self.weights(result)
        if self.weight_norm == "spectral":
            nW = np.linalg.norm(W, ord=2, axis=(1, 2))
        else:
            nW = np.linalg.norm(W.reshape(len(W), -1), axis=1)
        gam = np.diag(net.Gamma())
        c = 1.0 + (self.lphi() * float(np.max(gam)) * nW) ** 2
        phi = net.features(xp) - net.features(xr)
        a_plus_i = np.diag(net.A()) + 1.0
        lf = np.einsum("ni,ni->n", e, e * a_plus_i) + np.einsum("ni,nik,nk->n", e, W, phi * gam)
        pe = e @ net.projector().T
        lcost = -2.0 * self.beta * lf + self.beta * self.mu * c * np.einsum("ni,ni->n", e, pe)
        return {"norm_W": nW, "c_W": c, "V_e": 0.5 * np.einsum("ni,ni->n", e, e), "l_cost": lcost,
                "norm_x": np.linalg.norm(result.require_states("the network state norm")[:, :N_X], axis=1)}


# ---------------------------------------------------------------------- the ideal world (spec section 12)
def ideal_world(*, omega=None, lam: float = 5.0, mu: float = 2.0, gamma: float = 0.5, k: float = 0.45,
                beta: float = 1.0, t_final: float = 10.0, seed: int = 0, n_samples: int = 1001,
                rtol: float = 1e-12, atol: float = 1e-12) -> dict:
    """Closed loop of the law (P-26) with a plant that *is* the design model (P-6).

    Plant ``dx_p/dt = A x + W* Gamma z(x) + (x - x_p) + Omega u`` with seeded N(0, 1) ideal weights
    ``W*``; reference ``x_r = (sin t, cos 2t, 0.5 sin 3t, cos t)``; ``x_p(0) = (1, -1, 0.5, 0.2)``,
    ``x(0) = 0``, ``W(0) = 0``.  The cost ``int (l + u2^T R u2) dt`` is integrated as a state.

    Parameters
    ----------
    omega : (4, m) array, optional
        Input matrix; default ``I4`` (full actuation, where the proof holds).
    lam, mu, gamma, k, beta : float
        ``A = -lam I``, gain of u2, ``Gamma = gamma I``, tanh slope (= L_phi), cost scale.

    Returns
    -------
    dict with ``t`` (N,), ``e`` (N, 4), ``V``, ``Vdot`` (from the states), ``Vdot_lie``
    (``L_f V + L_g V u2``), ``bound`` (right side of P-25), ``J`` (``2 beta V + int cost``), ``V0``.
    """
    from scipy.integrate import solve_ivp

    omega = np.eye(4) if omega is None else np.asarray(omega, dtype=float)
    net = HORNN(n_states=4, activation="tanh", slope=k, a=lam, gamma=gamma, omega=tuple(map(tuple, omega)))
    Wstar = np.random.default_rng(seed).standard_normal((4, 4))
    A, G, Om = net.A(), net.Gamma(), net.omega_matrix()
    lphi, gnorm = k, gamma

    def reference(t):
        xr = np.array([np.sin(t), np.cos(2 * t), 0.5 * np.sin(3 * t), np.cos(t)])
        fr = np.array([np.cos(t), -2 * np.sin(2 * t), 1.5 * np.cos(3 * t), -np.sin(t)])
        return xr, fr

    def parts(t, s):
        xp, x, W = s[:4], s[4:8], s[8:24].reshape(4, 4)
        xr, fr = reference(t)
        terms = law_terms(net, mu, x, xp, xr, fr, W, lphi=lphi)
        u = terms["u"]
        dxp = A @ x + Wstar @ G @ net.features(x) + (x - xp) + Om @ u
        dx = net.rhs(x, W, u)
        dW = net.weight_rate(terms["e"], x)
        return xp, xr, fr, W, terms, dxp, dx, dW

    def rhs(t, s):
        xp, xr, fr, W, terms, dxp, dx, dW = parts(t, s)
        R = control_weight(net, mu, terms["c"], beta)
        u2 = terms["u2"]
        cost = running_cost(net, mu, terms["e"], W, xp, xr, beta=beta, lphi=lphi) + u2 @ R @ u2
        return np.concatenate([dxp, dx, dW.ravel(), [cost]])

    s0 = np.concatenate([[1.0, -1.0, 0.5, 0.2], np.zeros(4), np.zeros(16), [0.0]])
    t_eval = np.linspace(0.0, t_final, n_samples)
    sol = solve_ivp(rhs, (0.0, t_final), s0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    out = {k_: [] for k_ in ("e", "V", "Vdot", "Vdot_lie", "bound", "J")}
    for t, s in zip(sol.t, sol.y.T):
        xp, xr, fr, W, terms, dxp, dx, dW = parts(t, s)
        e = terms["e"]
        Wt = Wstar - W
        V = 0.5 * e @ e + 0.5 * np.sum(Wt * Wt)
        vdot = e @ (dxp - fr) - np.sum(Wt * dW)
        lf, lg = lie_derivatives(net, e, W, xp, xr)
        c = terms["c"]
        out["e"].append(e)
        out["V"].append(V)
        out["Vdot"].append(vdot)
        out["Vdot_lie"].append(lf + lg @ terms["u2"])
        out["bound"].append(-(lam - 1.0) * (e @ e) - (mu - 0.5) * c * (e @ e))
        out["J"].append(2.0 * beta * V + s[-1])
    res = {k_: np.asarray(v) for k_, v in out.items()}
    res["t"] = sol.t
    res["V0"] = float(res["V"][0])
    res["beta"] = beta
    res["status"] = sol.status
    return res

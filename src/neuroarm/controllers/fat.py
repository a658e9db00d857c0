"""FAT-based adaptive controller without regressor (Huang, Wu & Ting 2006), as used by the
painter-2dof paper; equations and corrections from the painter-2dof specification, section 6.

Errors (spec 6.1; note the sign, FAT uses ``e = q - q_d``)::

    e = q - q_d,   r = de + Lam e,   v = qd_d - Lam e,   a = qdd_d - Lam de

Control law (spec 6.2)::

    u = M_hat a + C_hat v + G_hat - Kd r

Function-approximation representation (spec 6.3): ``M_hat = W_M^T Z_M``, ``C_hat = W_C^T Z_C``,
``G_hat = W_G^T z`` with ``Z_M = Z_C = I_n (x) z(t)`` (Kronecker layout), ``z`` the Fourier basis of
:mod:`neuroarm.approximators.fourier`; so ``M_hat[i, j] = sum_b W_M[j beta + b, i] z_b``.

Update laws (spec 6.4, corrected)::

    dW_M = -Q_M^-1 (Z_M a r^T + sigma W_M),  dW_C = -Q_C^-1 (Z_C v r^T + sigma W_C),
    dW_G = -Q_G^-1 (z r^T + sigma W_G)

``update_law = "paper_literal"`` uses the paper's printed ``Z_M r a^T`` and ``Z_C r v^T`` instead
(a transposition; the closed loop then diverges in test E2, spec 10.1).

Controller state (row-major): ``vec(W_M)`` (n beta x n), ``vec(W_C)`` (n beta x n),
``vec(W_G)`` (beta x n): 30 states for n = 2, beta = 3, so 34 with q and qd.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel, step_kernel
from neuroarm.approximators.fourier import FourierBasis, fourier_term
from neuroarm.config import Vector, per_joint
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.layout import Layout

N = 2  # joints (the painter arm)
# cp: harmonics k, base frequency (rad/s), Lam (1/s), Kd (N m s/rad), the adaptation gains
# Q_M^-1, Q_C^-1, Q_G^-1, the sigma-modification, the printed-law flag, the freeze-on-saturation
# flag and the torque limits (N m) it compares with
LAYOUT = Layout(harmonics=(), omega=(), lam=N, kd=N, gm=(), gc=(), gg=(), sigma=(), literal=(), freeze=(),
                tau_max=N)
K_HARM, OMEGA, LAM, KD, GM, GC, GG, SIGMA, LITERAL, FREEZE, TAU_MAX = LAYOUT.offsets(*LAYOUT.names)
N_CP = LAYOUT.size


@step_kernel
def fat_step(cp, t, x, ref, tau, dx):
    """FAT control law (spec 6.2) and weight derivatives (spec 6.4) for a two-joint arm."""
    beta = 2 * int(cp[K_HARM]) + 1
    omega = cp[OMEGA]
    nb = N * beta
    om = 2 * N          # W_M offset in x
    oc = om + nb * N    # W_C
    og = oc + nb * N    # W_G
    e1 = x[0] - ref[0]
    e2 = x[1] - ref[1]
    de1 = x[2] - ref[2]
    de2 = x[3] - ref[3]
    lam1 = cp[LAM]
    lam2 = cp[LAM + 1]
    r1 = de1 + lam1 * e1
    r2 = de2 + lam2 * e2
    v1 = ref[2] - lam1 * e1
    v2 = ref[3] - lam2 * e2
    a1 = ref[4] - lam1 * de1
    a2 = ref[5] - lam2 * de2
    gm = cp[GM]
    gc = cp[GC]
    gg = cp[GG]
    sig = cp[SIGMA]
    literal = cp[LITERAL] != 0.0
    m11 = 0.0
    m12 = 0.0
    m21 = 0.0
    m22 = 0.0
    c11 = 0.0
    c12 = 0.0
    c21 = 0.0
    c22 = 0.0
    g1 = 0.0
    g2 = 0.0
    for b in range(beta):
        c, s = fourier_term((b + 1) // 2, omega, t)
        zb = s if (b > 0 and b % 2 == 0) else c
        # rows j*beta + b of column i hold the weights of entry (i, j)
        i11 = om + b * N          # W_M[b, 0]          -> M_hat[0, 0]
        i12 = om + (beta + b) * N  # W_M[beta + b, 0]   -> M_hat[0, 1]
        wm11 = x[i11]
        wm21 = x[i11 + 1]          # W_M[b, 1]         -> M_hat[1, 0]
        wm12 = x[i12]
        wm22 = x[i12 + 1]
        m11 += wm11 * zb
        m21 += wm21 * zb
        m12 += wm12 * zb
        m22 += wm22 * zb
        j11 = oc + b * N
        j12 = oc + (beta + b) * N
        wc11 = x[j11]
        wc21 = x[j11 + 1]
        wc12 = x[j12]
        wc22 = x[j12 + 1]
        c11 += wc11 * zb
        c21 += wc21 * zb
        c12 += wc12 * zb
        c22 += wc22 * zb
        k0 = og + b * N
        wg1 = x[k0]
        wg2 = x[k0 + 1]
        g1 += wg1 * zb
        g2 += wg2 * zb
        if literal:
            # paper as printed: Z_M r a^T (entry (jb + b, i) gets r_j z_b a_i)
            dx[i11] = -gm * (r1 * zb * a1 + sig * wm11)
            dx[i11 + 1] = -gm * (r1 * zb * a2 + sig * wm21)
            dx[i12] = -gm * (r2 * zb * a1 + sig * wm12)
            dx[i12 + 1] = -gm * (r2 * zb * a2 + sig * wm22)
            dx[j11] = -gc * (r1 * zb * v1 + sig * wc11)
            dx[j11 + 1] = -gc * (r1 * zb * v2 + sig * wc21)
            dx[j12] = -gc * (r2 * zb * v1 + sig * wc12)
            dx[j12 + 1] = -gc * (r2 * zb * v2 + sig * wc22)
        else:
            # corrected: Z_M a r^T (entry (j beta + b, i) gets a_j z_b r_i)
            dx[i11] = -gm * (a1 * zb * r1 + sig * wm11)
            dx[i11 + 1] = -gm * (a1 * zb * r2 + sig * wm21)
            dx[i12] = -gm * (a2 * zb * r1 + sig * wm12)
            dx[i12 + 1] = -gm * (a2 * zb * r2 + sig * wm22)
            dx[j11] = -gc * (v1 * zb * r1 + sig * wc11)
            dx[j11 + 1] = -gc * (v1 * zb * r2 + sig * wc21)
            dx[j12] = -gc * (v2 * zb * r1 + sig * wc12)
            dx[j12 + 1] = -gc * (v2 * zb * r2 + sig * wc22)
        dx[k0] = -gg * (zb * r1 + sig * wg1)
        dx[k0 + 1] = -gg * (zb * r2 + sig * wg2)
    u1 = m11 * a1 + m12 * a2 + c11 * v1 + c12 * v2 + g1 - cp[KD] * r1
    u2 = m21 * a1 + m22 * a2 + c21 * v1 + c22 * v2 + g2 - cp[KD + 1] * r2
    tau[0] = u1
    tau[1] = u2
    if cp[FREEZE] != 0.0 and (abs(u1) > cp[TAU_MAX] or abs(u2) > cp[TAU_MAX + 1]):
        for i in range(om, og + beta * N):
            dx[i] = 0.0


@register_controller
class FATAdaptive(Controller):
    """Regressor-free adaptive controller with Fourier-series estimates of M, C and G.

    Parameters
    ----------
    lam : float or (2,) floats
        ``Lam`` of ``r = de + Lam e``, 1/s (> 0).
    kd : float or (2,) floats
        Feedback gain ``Kd``, N m s/rad (> 0).
    q_m, q_c, q_g : float
        Adaptation matrices ``Q_M = q_m I``, ``Q_C = q_c I``, ``Q_G = q_g I`` (the gain is ``Q^-1``).
    harmonics : int
        Fourier harmonics ``k``; ``beta = 2 k + 1`` (the paper's Q sizes imply k = 1).
    omega_n : float
        Base frequency ``2 pi f_n`` of the basis, rad/s.
    update_law : {"corrected", "paper_literal"}
        Spec 6.4 corrected laws, or the paper's printed (transposed, divergent) laws.
    sigma_mod : float
        sigma-modification leakage (Huang & Chien), 0 = off.
    adapt_freeze_on_sat : bool
        Hold the weights while any commanded torque exceeds the arm's ``tau_max``.
    """

    units: ClassVar[dict[str, str]] = {"type": "-", "lam": "1/s", "kd": "N m s/rad", "q_m": "per law",
        "q_c": "per law", "q_g": "per law", "harmonics": "-", "omega_n": "rad/s", "update_law": "-",
        "sigma_mod": "per law", "adapt_freeze_on_sat": "-"}

    type: Literal["fat"] = "fat"
    diagnostic_units: ClassVar[dict[str, str]] = {
        "norm_W_M": "kg_m2", "norm_W_C": "kg_m2_s", "norm_W_G": "nm",
        **{f"M_hat_{i}{j}": "kg_m2" for i in (1, 2) for j in (1, 2)},
        **{f"C_hat_{i}{j}": "kg_m2_s" for i in (1, 2) for j in (1, 2)},
        **{f"G_hat_{i}": "nm" for i in (1, 2)}}
    kernel = fat_step
    lam: float | Vector = 20.0
    kd: float | Vector = 0.05
    q_m: float = Field(default=1.0, gt=0)
    q_c: float = Field(default=1.0, gt=0)
    q_g: float = Field(default=1.0, gt=0)
    harmonics: int = Field(default=1, ge=0)
    omega_n: float = Field(default=1.0, gt=0)
    update_law: Literal["corrected", "paper_literal"] = "corrected"
    sigma_mod: float = Field(default=0.0, ge=0)
    adapt_freeze_on_sat: bool = False

    @property
    def basis(self) -> FourierBasis:
        return FourierBasis(k=self.harmonics, omega_n=self.omega_n)

    def _check(self, arm):
        from neuroarm.errors import ConfigError

        if arm.n_dof != N:
            raise ConfigError(f"the FAT controller is written for 2 joints; the arm has {arm.n_dof}")
        lam = per_joint(self.lam, N, "controller.lam")
        kd = per_joint(self.kd, N, "controller.kd")
        if np.any(lam <= 0) or np.any(kd <= 0):
            raise ConfigError(f"controller.lam and controller.kd must be > 0; got {lam.tolist()}, {kd.tolist()}")
        return lam, kd

    def n_states(self, arm) -> int:
        beta = self.basis.size
        return 2 * (N * beta) * N + beta * N

    def parameters(self, arm) -> np.ndarray:
        lam, kd = self._check(arm)
        return LAYOUT.pack(harmonics=self.harmonics, omega=self.omega_n, lam=lam, kd=kd, gm=1.0 / self.q_m,
                           gc=1.0 / self.q_c, gg=1.0 / self.q_g, sigma=self.sigma_mod,
                           literal=float(self.update_law == "paper_literal"),
                           freeze=float(self.adapt_freeze_on_sat), tau_max=arm.torque_limit())

    def state_blocks(self, arm):
        beta = self.basis.size
        nm = N * beta * N
        return {"W_M": (slice(0, nm), (N * beta, N)), "W_C": (slice(nm, 2 * nm), (N * beta, N)),
                "W_G": (slice(2 * nm, 2 * nm + beta * N), (beta, N))}

    def weights(self, arm, xc: np.ndarray) -> dict[str, np.ndarray]:
        """Weight matrices from controller states ``xc`` (..., n_states): W_M, W_C (..., 2 beta, 2), W_G (..., beta, 2)."""
        xc = np.asarray(xc, dtype=float)
        return {name: xc[..., sl].reshape(xc.shape[:-1] + shape) for name, (sl, shape) in self.state_blocks(arm).items()}

    def estimates(self, arm, t, xc) -> dict[str, np.ndarray]:
        """``M_hat`` (N, 2, 2), ``C_hat`` (N, 2, 2) and ``G_hat`` (N, 2) along a run (spec 6.3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = self.weights(arm, np.atleast_2d(xc))
        z = self.basis.z(t)                       # (T, beta)
        beta = z.shape[1]
        out = {}
        for name, key in (("M_hat", "W_M"), ("C_hat", "W_C")):
            W = w[key].reshape(len(t), N, beta, N)  # [t, j, b, i]
            out[name] = np.einsum("tjbi,tb->tij", W, z)
        out["G_hat"] = np.einsum("tbi,tb->ti", w["W_G"], z)
        return out

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        out = super().diagnostics(result)
        est = self.estimates(result.plant, result.t, result.require_states("the FAT estimates M_hat, C_hat, G_hat"))
        for i in range(N):
            for j in range(N):
                out[f"M_hat_{i + 1}{j + 1}"] = est["M_hat"][:, i, j]
                out[f"C_hat_{i + 1}{j + 1}"] = est["C_hat"][:, i, j]
            out[f"G_hat_{i + 1}"] = est["G_hat"][:, i]
        return out

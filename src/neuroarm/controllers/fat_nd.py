"""FAT-based adaptive control without regressor (Huang, Wu & Ting 2006) for n joints.

The law of :mod:`neuroarm.controllers.fat` (painter-2dof specification, section 6, after Huang
& Chien), whose regressors are n-joint by construction:

    e = q - q_d,  r = de + Lam e,  v = qd_d - Lam e,  a = qdd_d - Lam de
    u = M_hat a + C_hat v + G_hat - Kd r
    M_hat = W_M^T Z_M,  C_hat = W_C^T Z_C,  G_hat = W_G^T z,   Z_M = Z_C = I_n (x) z(t)

so ``M_hat[i, j] = sum_b W_M[j beta + b, i] z_b`` with ``z`` the Fourier basis (beta,) of
:mod:`neuroarm.approximators.fourier`, and the (corrected) update laws

    dW_M = -Q_M^-1 (Z_M a r^T + sigma W_M),  dW_C = -Q_C^-1 (Z_C v r^T + sigma W_C),
    dW_G = -Q_G^-1 (z r^T + sigma W_G)

(``update_law = "paper_literal"``: the printed, transposed ``Z_M r a^T``, ``Z_C r v^T``).
Controller state (row-major): ``vec(W_M)`` (n beta x n), ``vec(W_C)`` (n beta x n),
``vec(W_G)`` (beta x n), ``(2 n + 1) n beta`` states.  One compiled kernel for every ``n``.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from neuroarm._jit import step_kernel
from neuroarm.approximators.fourier import fourier_term
from neuroarm.config import per_joint
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.controllers.fat import FATAdaptive
from neuroarm.errors import ConfigError
from neuroarm.layout import Layout

# cp: harmonics k, base frequency (rad/s), the adaptation gains Q_M^-1, Q_C^-1, Q_G^-1, the
# sigma-modification, the printed-law and freeze-on-saturation flags, then per joint (a tail of
# 3 n): Lam (1/s), Kd (N m s/rad) and the torque limits (N m)
LAYOUT = Layout(harmonics=(), omega=(), gm=(), gc=(), gg=(), sigma=(), literal=(), freeze=(), joint=None)
K_HARM, OMEGA, GM, GC, GG, SIGMA, LITERAL, FREEZE, JOINT = LAYOUT.offsets(*LAYOUT.names)


@step_kernel
def _errors(cp, x, ref, n, i):
    """``(r_i, v_i, a_i)`` of joint i, with FAT's ``e = q - q_d``."""
    lam = cp[JOINT + i]
    e = x[i] - ref[i]
    de = x[n + i] - ref[n + i]
    return de + lam * e, ref[n + i] - lam * e, ref[2 * n + i] - lam * de


@step_kernel
def fat_n_step(cp, t, x, ref, tau, dx):
    """FAT control law and weight derivatives for n joints (module notes)."""
    n = tau.shape[0]
    beta = 2 * int(cp[K_HARM]) + 1
    omega = cp[OMEGA]
    nb = n * beta
    om = 2 * n          # W_M in x
    oc = om + nb * n    # W_C
    og = oc + nb * n    # W_G
    gm = cp[GM]
    gc = cp[GC]
    gg = cp[GG]
    sig = cp[SIGMA]
    literal = cp[LITERAL] != 0.0
    for i in range(n):
        tau[i] = 0.0
    for b in range(beta):
        c, s = fourier_term((b + 1) // 2, omega, t)
        zb = s if (b > 0 and b % 2 == 0) else c
        for i in range(n):  # column i: the weights of row i of M_hat, C_hat and of G_hat[i]
            r_i, v_i, a_i = _errors(cp, x, ref, n, i)
            for j in range(n):
                r_j, v_j, a_j = _errors(cp, x, ref, n, j)
                im = om + (j * beta + b) * n + i  # W_M[j beta + b, i] -> M_hat[i, j]
                ic = oc + (j * beta + b) * n + i
                wm = x[im]
                wc = x[ic]
                tau[i] += (wm * a_j + wc * v_j) * zb
                if literal:
                    dx[im] = -gm * (r_j * zb * a_i + sig * wm)
                    dx[ic] = -gc * (r_j * zb * v_i + sig * wc)
                else:
                    dx[im] = -gm * (a_j * zb * r_i + sig * wm)
                    dx[ic] = -gc * (v_j * zb * r_i + sig * wc)
            k0 = og + b * n + i
            wg = x[k0]
            tau[i] += wg * zb
            dx[k0] = -gg * (zb * r_i + sig * wg)
    saturated = False
    for i in range(n):
        r_i, v_i, a_i = _errors(cp, x, ref, n, i)
        tau[i] -= cp[JOINT + n + i] * r_i
        if abs(tau[i]) > cp[JOINT + 2 * n + i]:
            saturated = True
    if cp[FREEZE] != 0.0 and saturated:
        for i in range(om, og + beta * n):
            dx[i] = 0.0


@register_controller
class FATSerial(FATAdaptive):
    """Regressor-free adaptive controller with Fourier-series estimates of M, C and G, n joints.

    The parameters of :class:`~neuroarm.controllers.fat.FATAdaptive`; ``lam`` and ``kd`` take
    one value or one per joint.  At n = 2 this is that controller's law and update (the
    arithmetic summed in another order: equal to rounding).
    """

    type: Literal["fat_n"] = "fat_n"
    # the estimates' entries are named by single-digit joint numbers (M_hat_ij), up to 9 joints
    diagnostic_units: ClassVar[dict[str, str]] = {
        "norm_W_M": "kg_m2", "norm_W_C": "kg_m2_s", "norm_W_G": "nm",
        **{f"M_hat_{i}{j}": "kg_m2" for i in range(1, 10) for j in range(1, 10)},
        **{f"G_hat_{i}": "nm" for i in range(1, 10)}}
    kernel = fat_n_step

    def _gains(self, arm):
        n = arm.n_dof
        lam = per_joint(self.lam, n, "controller.lam")
        kd = per_joint(self.kd, n, "controller.kd")
        if np.any(lam <= 0) or np.any(kd <= 0):
            raise ConfigError(f"controller.lam and controller.kd must be > 0; got {lam.tolist()}, {kd.tolist()}")
        return lam, kd

    def n_states(self, arm) -> int:
        n, beta = arm.n_dof, self.basis.size
        return (2 * n + 1) * n * beta

    def parameters(self, arm) -> np.ndarray:
        lam, kd = self._gains(arm)
        return LAYOUT.pack(harmonics=self.harmonics, omega=self.omega_n, gm=1.0 / self.q_m, gc=1.0 / self.q_c,
                           gg=1.0 / self.q_g, sigma=self.sigma_mod, literal=float(self.update_law == "paper_literal"),
                           freeze=float(self.adapt_freeze_on_sat), joint=np.concatenate([lam, kd, arm.torque_limit()]))

    def state_blocks(self, arm):
        n, beta = arm.n_dof, self.basis.size
        nm = n * beta * n
        return {"W_M": (slice(0, nm), (n * beta, n)), "W_C": (slice(nm, 2 * nm), (n * beta, n)),
                "W_G": (slice(2 * nm, 2 * nm + beta * n), (beta, n))}

    def estimates(self, arm, t, xc) -> dict[str, np.ndarray]:
        """``M_hat`` (N, n, n), ``C_hat`` (N, n, n) and ``G_hat`` (N, n) along a run."""
        n = arm.n_dof
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = self.weights(arm, np.atleast_2d(xc))
        z = self.basis.z(t)
        beta = z.shape[1]
        out = {}
        for name, key in (("M_hat", "W_M"), ("C_hat", "W_C")):
            W = w[key].reshape(len(t), n, beta, n)  # [t, j, b, i]
            out[name] = np.einsum("tjbi,tb->tij", W, z)
        out["G_hat"] = np.einsum("tbi,tb->ti", w["W_G"], z)
        return out

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        out = Controller.diagnostics(self, result)  # the norms; the estimates differ from the two-link FAT's
        est = self.estimates(result.plant, result.t, result.require_states("the FAT estimates M_hat, G_hat"))
        n = result.plant.n_dof
        for i in range(n):
            for j in range(n):
                out[f"M_hat_{i + 1}{j + 1}"] = est["M_hat"][:, i, j]
            out[f"G_hat_{i + 1}"] = est["G_hat"][:, i]
        return out

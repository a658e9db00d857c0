"""Slotine & Li (1987): the classic adaptive computed-torque controller, for the two-link arm.

J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators", Int. J. Robotics
Research 6(3), 49-59, 1987, Section 3 (the adaptive controller and its Lyapunov proof).  With
the tracking error ``q~ = q - q_d`` (the paper's sign; neuroarm's ``SimResult.error`` is
``q_d - q``), the sliding variable and the reference velocity are::

    s = dq~ + Lam q~,     qd_r = qd_d - Lam q~,     qdd_r = qdd_d - Lam dq~

and the law and the adaptation law::

    tau   = Y(q, qd, qd_r, qdd_r) a_hat - K_D s
    da_hat/dt = -Gamma Y^T s

where ``Y a = M(q) qdd_r + C(q, qd) qd_r + g(q) + F_v qd`` is linear in the parameters ``a``
(C the Christoffel factorisation, so that dM/dt - 2 C is skew).  ``V = 1/2 s^T M s + 1/2
a~^T Gamma^-1 a~`` (``a~ = a_hat - a``) then has ``dV/dt = -s^T K_D s <= 0`` for a plant with
exactly this structure (no Coulomb friction, no disturbance, no torque limit).

Two-link parameters (the arm of :mod:`neuroarm.plants.kernels`)::

    a1 = m1 lc1^2 + m2 l1^2 + I1 + jr1      a2 = m2 lc2^2 + I2      a3 = m2 l1 lc2      a4 = jr2
    a5 = (m1 lc1 + m2 l1) g                 a6 = m2 lc2 g           a7 = fv1            a8 = fv2

so that ``M11 = a1 + a2 + 2 a3 cos q2``, ``M12 = a2 + a3 cos q2``, ``M22 = a2 + a4``,
``C = a3 sin q2 [[-qd2, -(qd1 + qd2)], [qd1, 0]]``, ``g1 = a5 cos q1 + a6 cos(q1 + q2)``,
``g2 = a6 cos(q1 + q2)``.  Controller state: ``a_hat`` (8,).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel, step_kernel
from neuroarm.config import Vector, per_joint
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.errors import ConfigError
from neuroarm.layout import Layout
from neuroarm.plants import kernels as pk
from neuroarm.plants.two_link import TwoLinkArm

N = 2
N_PARAMS = 8
LAYOUT = Layout(lam=N, kd=N, gamma=N_PARAMS)
_LAM, _KD, _GAMMA = LAYOUT.offsets("lam", "kd", "gamma")
_A0 = 2 * N  # a_hat in the closed-loop state x = [q, qd, a_hat]


@kernel
def regressor_rows(q1, q2, qd1, qd2, vr1, vr2, ar1, ar2):
    """The two rows of ``Y(q, qd, qd_r, qdd_r)`` (8 entries each) as a 16-tuple, row 1 first."""
    c1 = math.cos(q1)
    c2 = math.cos(q2)
    s2 = math.sin(q2)
    c12 = c1 * c2 - math.sin(q1) * s2
    y13 = c2 * (2.0 * ar1 + ar2) - s2 * (qd2 * vr1 + (qd1 + qd2) * vr2)
    y23 = c2 * ar1 + s2 * qd1 * vr1
    return (ar1, ar1 + ar2, y13, 0.0, c1, c12, qd1, 0.0,
            0.0, ar1 + ar2, y23, ar2, 0.0, c12, 0.0, qd2)


@step_kernel
def slotine_li_step(cp, t, x, ref, tau, dx):
    """``tau = Y a_hat - K_D s`` and ``da_hat/dt = -Gamma Y^T s`` (Slotine & Li 1987, Section 3)."""
    e1 = x[0] - ref[0]
    e2 = x[1] - ref[1]
    de1 = x[2] - ref[2]
    de2 = x[3] - ref[3]
    l1 = cp[_LAM]
    l2 = cp[_LAM + 1]
    s1 = de1 + l1 * e1
    s2 = de2 + l2 * e2
    y = regressor_rows(x[0], x[1], x[2], x[3], ref[2] - l1 * e1, ref[3] - l2 * e2, ref[4] - l1 * de1,
                       ref[5] - l2 * de2)
    u1 = 0.0
    u2 = 0.0
    for k in range(N_PARAMS):
        a = x[_A0 + k]
        u1 += y[k] * a
        u2 += y[N_PARAMS + k] * a
        dx[_A0 + k] = -cp[_GAMMA + k] * (y[k] * s1 + y[N_PARAMS + k] * s2)
    tau[0] = u1 - cp[_KD] * s1
    tau[1] = u2 - cp[_KD + 1] * s2


def true_parameters(arm: TwoLinkArm) -> np.ndarray:
    """The parameters ``a`` (8,) of a two-link arm in the order of the regressor."""
    p = arm.parameters()
    return np.array([p[pk.M1] * p[pk.LC1] ** 2 + p[pk.M2] * p[pk.L1] ** 2 + p[pk.I1] + p[pk.JR1],
                     p[pk.M2] * p[pk.LC2] ** 2 + p[pk.I2], p[pk.M2] * p[pk.L1] * p[pk.LC2], p[pk.JR2],
                     (p[pk.M1] * p[pk.LC1] + p[pk.M2] * p[pk.L1]) * p[pk.G], p[pk.M2] * p[pk.LC2] * p[pk.G],
                     p[pk.FV1], p[pk.FV2]])


def regressor(q, qd, qd_r, qdd_r) -> np.ndarray:
    """``Y(q, qd, qd_r, qdd_r)``, shape (2, 8) (numpy; the kernel's rows)."""
    return np.array(regressor_rows.py_func(*q, *qd, *qd_r, *qdd_r)).reshape(N, N_PARAMS)


@register_controller
class SlotineLi(Controller):
    """Slotine-Li adaptive controller on the two-link arm's eight-parameter regressor.

    Parameters
    ----------
    lam : float or (2,) floats
        ``Lam`` of ``s = dq~ + Lam q~``, 1/s (> 0).
    kd : float or (2,) floats
        ``K_D``, N m s/rad (> 0).
    gamma : float or (8,) floats
        Adaptation gains, the diagonal of ``Gamma`` (>= 0; 0 freezes that parameter).
    initial_model : TwoLinkArm, optional
        Start the estimates at this arm's parameters; default ``a_hat(0) = 0``.
    """

    type: Literal["slotine_li"] = "slotine_li"
    units: ClassVar[dict[str, str]] = {"type": "-", "lam": "1/s", "kd": "N m s/rad", "gamma": "per law",
        "initial_model": "-"}
    diagnostic_units: ClassVar[dict[str, str]] = {"norm_a_hat": "mixed", "lyapunov_V": "j"}
    kernel = slotine_li_step
    lam: float | Vector = 5.0
    kd: float | Vector = 20.0
    gamma: float | Vector = 1.0
    initial_model: TwoLinkArm | None = None

    def n_states(self, arm) -> int:
        return N_PARAMS

    def _gains(self, arm):
        if arm.n_dof != N:
            raise ConfigError(f"slotine_li uses the two-link regressor; the arm has {arm.n_dof} joints")
        lam = per_joint(self.lam, N, "controller.lam")
        kd = per_joint(self.kd, N, "controller.kd")
        gamma = per_joint(self.gamma, N_PARAMS, "controller.gamma")
        if np.any(lam <= 0) or np.any(kd <= 0) or np.any(gamma < 0):
            raise ConfigError(f"controller.lam and controller.kd must be > 0 and controller.gamma >= 0; "
                              f"got {lam.tolist()}, {kd.tolist()}, {gamma.tolist()}")
        return lam, kd, gamma

    def parameters(self, arm) -> np.ndarray:
        lam, kd, gamma = self._gains(arm)
        return LAYOUT.pack(lam=lam, kd=kd, gamma=gamma)

    def initial_state(self, arm, q0, qd0) -> np.ndarray:
        return np.zeros(N_PARAMS) if self.initial_model is None else true_parameters(self.initial_model)

    def state_blocks(self, arm):
        return {"a_hat": (slice(0, N_PARAMS), (N_PARAMS,))}

    def lyapunov(self, result) -> np.ndarray:
        """``V = 1/2 s^T M(q) s + 1/2 a~^T Gamma^-1 a~`` along a run, J (the plant's true ``a``;
        parameters with gamma = 0 are left out of the second term)."""
        lam, _, gamma = self._gains(result.plant)
        e = -result.error
        s = -result.error_rate + e * lam
        M = np.array([result.plant.mass_matrix(q) for q in result.q])
        a_err = result.require_states("the Lyapunov function V") - true_parameters(result.plant)
        inv = np.divide(1.0, gamma, out=np.zeros_like(gamma), where=gamma > 0)
        return 0.5 * np.einsum("ti,tij,tj->t", s, M, s) + 0.5 * np.einsum("tk,k,tk->t", a_err, inv, a_err)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        return {**super().diagnostics(result), "lyapunov_V": self.lyapunov(result)}

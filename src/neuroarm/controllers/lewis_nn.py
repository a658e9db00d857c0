"""Multilayer neural-net robot controller (Lewis, Yesildirek & Liu 1996), as used by the
painter-2dof paper; equations from the painter-2dof specification, section 7.

Errors (spec 7.1; the NN section uses ``e = q_d - q``): ``r = de + Lam e``.

Network (spec 7.2): input ``x = [e, de, q_d, qd_d, qdd_d, 1]`` (11,), hidden
``sigma(V^T x)`` (N_h,), linear output ``f_hat = W^T sigma(V^T x)`` (2,).

Control law (spec 7.3): ``u = f_hat + Kv r - v_r``.

Variant (a), backprop-like tuning (spec 7.4)::

    dW = F sigma r^T,   dV = G x (sigma'^T W r)^T,   v_r = 0

Variant (b), robust tuning with e-modification (spec 7.5, Lewis 1996 Theorem 3.1)::

    dW = F sigma r^T - F sigma' V^T x r^T - kappa F |r| W
    dV = G x (sigma'^T W r)^T - kappa G |r| V
    v_r = -Kz (|Z|_F + Z_B) r,   |Z|_F^2 = |W|_F^2 + |V|_F^2

``F = f I``, ``G = g I``.  Controller state (row-major): ``vec(W)`` (N_h x 2) then ``vec(V)``
(11 x N_h); 20 + 110 = 130 states for N_h = 10, 134 with q and qd.

The kernel runs one pass over the hidden units: each unit's pre-activation, its output
contribution and the derivatives of its weights need only that unit's column of V and row of W,
so nothing is stored between units (no scratch arrays).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel, step_kernel
from neuroarm.approximators.mlp import MLP, sigmoid_and_slope
from neuroarm.config import Vector, per_joint
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.layout import Layout

N = 2
# cp: hidden units, sigmoid slope and sign, Lam (1/s), Kv (N m s/rad), the learning rates F, G, the
# robust gains kappa, Kz, Z_B, the weights of the backprop and robust terms (0/1), the
# freeze-on-saturation flag and the torque limits (N m) it compares with
LAYOUT = Layout(n_hidden=(), alpha=(), sign=(), lam=N, kv=N, f=(), g=(), kappa=(), kz=(), zb=(), c_bp=(),
                c_rob=(), freeze=(), tau_max=N)
NH, ALPHA, SIGN, LAM, KV, FW, GV, KAPPA, KZ, ZB, C_BP, C_ROB, FREEZE, TAU_MAX = LAYOUT.offsets(*LAYOUT.names)
N_CP = LAYOUT.size
N_IN = 5 * N + 1
OW = 2 * N  # offset of W in the full state


@step_kernel
def lewis_nn_step(cp, t, x, ref, tau, dx):
    """NN control law (spec 7.3) with weight tuning (spec 7.4 / 7.5) for a two-joint arm."""
    nh = int(cp[NH])
    alpha = cp[ALPHA]
    sgn = cp[SIGN]
    ov = OW + 2 * nh
    n_w = 2 * nh + N_IN * nh
    # network inputs x = [e, de, q_d, qd_d, qdd_d, 1]
    x0 = ref[0] - x[0]
    x1 = ref[1] - x[1]
    x2 = ref[2] - x[2]
    x3 = ref[3] - x[3]
    x4 = ref[0]
    x5 = ref[1]
    x6 = ref[2]
    x7 = ref[3]
    x8 = ref[4]
    x9 = ref[5]
    r1 = x2 + cp[LAM] * x0
    r2 = x3 + cp[LAM + 1] * x1
    rn = math.sqrt(r1 * r1 + r2 * r2)
    z2 = 0.0
    for i in range(OW, OW + n_w):
        z2 += x[i] * x[i]
    fw = cp[FW]
    gv = cp[GV]
    bp = cp[C_BP]
    rob = cp[C_ROB]
    kap = cp[KAPPA]
    dw = kap * fw * rn
    dv = kap * gv * rn
    f1 = 0.0
    f2 = 0.0
    for j in range(nh):
        # column j of V: V[k, j] = x[ov + k nh + j]
        p = ov + j
        zeta = (x[p] * x0 + x[p + nh] * x1 + x[p + 2 * nh] * x2 + x[p + 3 * nh] * x3
                + x[p + 4 * nh] * x4 + x[p + 5 * nh] * x5 + x[p + 6 * nh] * x6 + x[p + 7 * nh] * x7
                + x[p + 8 * nh] * x8 + x[p + 9 * nh] * x9 + x[p + 10 * nh])
        s, sp = sigmoid_and_slope(zeta, alpha, sgn)
        q = OW + 2 * j
        w1 = x[q]
        w2 = x[q + 1]
        f1 += w1 * s
        f2 += w2 * s
        hw = bp * s - rob * sp * zeta
        dx[q] = fw * hw * r1 - dw * w1
        dx[q + 1] = fw * hw * r2 - dw * w2
        c = gv * bp * sp * (w1 * r1 + w2 * r2)
        dx[p] = c * x0 - dv * x[p]
        dx[p + nh] = c * x1 - dv * x[p + nh]
        dx[p + 2 * nh] = c * x2 - dv * x[p + 2 * nh]
        dx[p + 3 * nh] = c * x3 - dv * x[p + 3 * nh]
        dx[p + 4 * nh] = c * x4 - dv * x[p + 4 * nh]
        dx[p + 5 * nh] = c * x5 - dv * x[p + 5 * nh]
        dx[p + 6 * nh] = c * x6 - dv * x[p + 6 * nh]
        dx[p + 7 * nh] = c * x7 - dv * x[p + 7 * nh]
        dx[p + 8 * nh] = c * x8 - dv * x[p + 8 * nh]
        dx[p + 9 * nh] = c * x9 - dv * x[p + 9 * nh]
        dx[p + 10 * nh] = c - dv * x[p + 10 * nh]
    kr = cp[KZ] * (math.sqrt(z2) + cp[ZB])
    u1 = f1 + (cp[KV] + kr) * r1
    u2 = f2 + (cp[KV + 1] + kr) * r2
    tau[0] = u1
    tau[1] = u2
    if cp[FREEZE] != 0.0 and (abs(u1) > cp[TAU_MAX] or abs(u2) > cp[TAU_MAX + 1]):
        for i in range(OW, OW + n_w):
            dx[i] = 0.0


@register_controller
class LewisNN(Controller):
    """Two-layer NN controller with backprop-like (a) or robust e-modification (b) tuning.

    Parameters
    ----------
    variant : {"a", "b"}
        (a) spec 7.4 ideal-case tuning, ``v_r = 0``; (b) spec 7.5 robust tuning.
    n_hidden : int
        Hidden units ``N_h`` (paper: 10).
    lam, kv : float or (2,) floats
        ``Lam`` (1/s) and ``Kv`` (N m s/rad), > 0.
    f, g : float
        Learning rates ``F = f I`` (N_h x N_h) and ``G = g I`` (11 x 11).
    kappa : float
        e-modification gain (variant b).
    kz, zb : float
        Robustifying gain ``Kz`` and ideal-weight bound ``Z_B`` (variant b).
    sigmoid : {"lewis", "paper"}
        Increasing logistic (default) or the paper's printed decreasing form.
    alpha : float
        Sigmoid slope.
    v0_seed, v0_scale : int, float
        ``V(0) = default_rng(v0_seed).uniform(-v0_scale, v0_scale, (11, N_h))``; ``W(0) = 0``.
    adapt_freeze_on_sat : bool
        Hold the weights while any commanded torque exceeds the arm's ``tau_max``.
    """

    units: ClassVar[dict[str, str]] = {"type": "-", "variant": "-", "n_hidden": "-", "lam": "1/s", "kv": "N m s/rad",
        "f": "per law", "g": "per law", "kappa": "per law", "kz": "per law", "zb": "per law", "sigmoid": "-",
        "alpha": "1", "v0_seed": "-", "v0_scale": "per law", "adapt_freeze_on_sat": "-"}

    type: Literal["lewis_nn"] = "lewis_nn"
    # V maps the mixed-unit input vector (rad, rad/s, rad/s^2 entries) to the hidden layer
    diagnostic_units: ClassVar[dict[str, str]] = {"norm_W": "nm", "norm_V": "mixed", "norm_Z": "mixed"}
    kernel = lewis_nn_step
    inline_kernel = False  # a large law: called, not inlined four times (same numbers, same speed)
    diagnostics_from_norms = True
    variant: Literal["a", "b"] = "b"
    n_hidden: int = Field(default=10, ge=1)
    lam: float | Vector = 20.0
    kv: float | Vector = 0.05
    f: float = Field(default=10.0, gt=0)
    g: float = Field(default=10.0, gt=0)
    kappa: float = Field(default=0.1, ge=0)
    kz: float = Field(default=0.01, ge=0)
    zb: float = Field(default=1.0, ge=0)
    sigmoid: Literal["lewis", "paper"] = "lewis"
    alpha: float = Field(default=1.0, gt=0)
    v0_seed: int = 0
    v0_scale: float = Field(default=0.1, ge=0)
    adapt_freeze_on_sat: bool = False

    @property
    def mlp(self) -> MLP:
        return MLP(n_in=N_IN, n_hidden=self.n_hidden, n_out=N, sigmoid=self.sigmoid, alpha=self.alpha)

    def n_states(self, arm) -> int:
        return self.mlp.n_weights

    def parameters(self, arm) -> np.ndarray:
        from neuroarm.errors import ConfigError

        if arm.n_dof != N:
            raise ConfigError(f"the Lewis NN controller is written for 2 joints; the arm has {arm.n_dof}")
        lam = per_joint(self.lam, N, "controller.lam")
        kv = per_joint(self.kv, N, "controller.kv")
        if np.any(lam <= 0) or np.any(kv <= 0):
            raise ConfigError(f"controller.lam and controller.kv must be > 0; got {lam.tolist()}, {kv.tolist()}")
        robust = self.variant == "b"
        return LAYOUT.pack(n_hidden=self.n_hidden, alpha=self.alpha, sign=self.mlp.sign, lam=lam, kv=kv, f=self.f,
                           g=self.g, kappa=self.kappa if robust else 0.0, kz=self.kz if robust else 0.0,
                           zb=self.zb if robust else 0.0, c_bp=1.0, c_rob=1.0 if robust else 0.0,
                           freeze=float(self.adapt_freeze_on_sat), tau_max=arm.torque_limit())

    def initial_V(self) -> np.ndarray:
        """``V(0)``, (11, N_h): rows the inputs in the order of spec 7.2, columns the hidden units."""
        return self.mlp.initial_V(self.v0_seed, self.v0_scale)

    def initial_state(self, arm, q0, qd0) -> np.ndarray:
        return np.concatenate([np.zeros(self.n_hidden * N), self.initial_V().ravel()])

    def state_blocks(self, arm):
        nw = self.n_hidden * N
        return {"W": (slice(0, nw), (self.n_hidden, N)),
                "V": (slice(nw, nw + N_IN * self.n_hidden), (N_IN, self.n_hidden))}

    def norm_slices(self, arm) -> dict[str, slice]:
        """``W``, ``V`` and ``Z = [W; V]`` (the two blocks are adjacent in ``xc``)."""
        blocks = self.state_blocks(arm)
        return {"W": blocks["W"][0], "V": blocks["V"][0], "Z": slice(blocks["W"][0].start, blocks["V"][0].stop)}

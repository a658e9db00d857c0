"""Kim & Lewis (2000): H-J-B optimal computed-torque control (OCTC) and the CMAC controller.

Errors ``e = q_d - q``, ``de = qd_d - qd`` (9), filtered error ``r = de + Lam e`` (10),
``z = [e, r]``.  Both controllers take the weights ``Q11, Q12, Q22`` of the cost (21)-(22) and
obtain ``K, Lam, R`` from Theorem 1 (:func:`neuroarm.controllers.hjb_design.hjb_design`).

* :class:`OCTC`, eq. (34): ``tau = h_hat(x) + R^-1 r`` with the robot function (12)
  ``h = M (qdd_d + Lam de) + V_m (qd_d + Lam e) + F_v qd + f_c + g + tau_d`` evaluated on the
  controller's model of the arm (which may omit terms).
* :class:`CMACController`, eqs. (40), (44), (45): ``tau = W^T phi(x) + R^-1 r + k_z r / (||r|| + delta)``
  and ``dW/dt = Gamma (phi r^T - kappa ||z|| W)``, the weights integrated with the arm.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from neuroarm._jit import kernel, step_kernel
from neuroarm.approximators.cmac import CMAC, SOURCE_ERROR, SOURCE_REF, features_into, field_value, input_value
from neuroarm.config import Vector
from neuroarm.controllers.base import Controller, register_controller
from neuroarm.controllers.hjb_design import HJBDesign, hjb_design
from neuroarm.errors import ConfigError
from neuroarm.layout import Layout
from neuroarm.plants import kernels as pk
from neuroarm.plants.two_link import TwoLinkArm

Weight = float | Vector | list[Vector]
"""A weighting block: scalar (times I), diagonal entries, or a matrix given by rows."""

# ---------------------------------------------------------------------------------- OCTC
# cp: the model arm, Lam and R^-1 (row-major), the 0/1 flags, and the disturbance model
# (amplitude N m, omega rad/s, phase rad) of joint 1 then joint 2
OCTC_LAYOUT = Layout(model=pk.N_PARAMS, lam=(2, 2), rinv=(2, 2), drop_gravity=(), friction=(), disturbance=(),
                     dist=(2, 3))
_O_LAM, _O_RINV, _O_DROP_G, _O_FRICTION, _O_DISTURBANCE, _O_DIST = OCTC_LAYOUT.offsets(
    "lam", "rinv", "drop_gravity", "friction", "disturbance", "dist")


@step_kernel
def octc_step(cp, t, x, ref, tau, dx):
    """OCTC torque (34), ``tau = h_hat(x) + R^-1 r``, with ``h`` of (12) on the model in ``cp``."""
    q1, q2, qd1, qd2 = x[0], x[1], x[2], x[3]
    e1 = ref[0] - q1
    e2 = ref[1] - q2
    de1 = ref[2] - qd1
    de2 = ref[3] - qd2
    l11, l12, l21, l22 = cp[_O_LAM], cp[_O_LAM + 1], cp[_O_LAM + 2], cp[_O_LAM + 3]
    r1 = de1 + l11 * e1 + l12 * e2
    r2 = de2 + l21 * e1 + l22 * e2
    a1 = ref[4] + l11 * de1 + l12 * de2  # qdd_d + Lam de
    a2 = ref[5] + l21 * de1 + l22 * de2
    v1 = ref[2] + l11 * e1 + l12 * e2  # qd_d + Lam e
    v2 = ref[3] + l21 * e1 + l22 * e2
    m11, m12, m22 = pk.mass_matrix(cp, q2)
    c11, c12, c21, c22 = pk.coriolis_matrix(cp, q2, qd1, qd2)
    g1, g2 = pk.gravity(cp, q1, q2)
    h1 = m11 * a1 + m12 * a2 + c11 * v1 + c12 * v2 + g1
    h2 = m12 * a1 + m22 * a2 + c21 * v1 + c22 * v2 + g2
    if cp[_O_DROP_G] != 0.0:
        # drop the link-1 gravity term, (m1 + m2) g a1 cos q1 for the point-mass arm
        h1 -= (cp[pk.M1] * cp[pk.LC1] + cp[pk.M2] * cp[pk.L1]) * cp[pk.G] * math.cos(q1)
    if cp[_O_FRICTION] != 0.0:
        f1, f2 = pk.friction(cp, qd1, qd2)
        h1 += f1
        h2 += f2
    if cp[_O_DISTURBANCE] != 0.0:
        h1 += cp[_O_DIST] * math.sin(cp[_O_DIST + 1] * t + cp[_O_DIST + 2])
        h2 += cp[_O_DIST + 3] * math.sin(cp[_O_DIST + 4] * t + cp[_O_DIST + 5])
    tau[0] = h1 + cp[_O_RINV] * r1 + cp[_O_RINV + 1] * r2
    tau[1] = h2 + cp[_O_RINV + 2] * r1 + cp[_O_RINV + 3] * r2


def mass_matrices(arm, q2) -> np.ndarray:
    """``M(q)`` of a two-link arm for many ``q2`` at once, shape (N, 2, 2), kg m^2."""
    p = arm.parameters()
    q2 = np.asarray(q2, dtype=float)
    out = np.empty((q2.size, 2, 2))
    # same expressions as neuroarm.plants.kernels.mass_matrix
    m2, l1, lc2 = p[pk.M2], p[pk.L1], p[pk.LC2]
    c2 = np.cos(q2)
    b = m2 * (lc2 * lc2 + l1 * lc2 * c2) + p[pk.I2]
    out[:, 0, 0] = (p[pk.M1] * p[pk.LC1] * p[pk.LC1] + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2)
                    + p[pk.I1] + p[pk.I2] + p[pk.JR1])
    out[:, 0, 1] = out[:, 1, 0] = b
    out[:, 1, 1] = m2 * lc2 * lc2 + p[pk.I2] + p[pk.JR2]
    return out


class _HJBWeights(Controller):
    """Weights of the cost (21)-(22); the defaults are design D1 of the specification
    (``K = 3 I``, ``Lam = 5 I``, ``R^-1 = 30 I``; the paper's (59)-(60) are illegible)."""

    units: ClassVar[dict[str, str]] = {"type": "-", "Q11": "per law", "Q12": "per law", "Q22": "N m s/rad"}

    Q11: Weight = 30.0
    Q12: Weight = -3.0
    Q22: Weight = 30.0

    def design(self, arm=None) -> HJBDesign:
        """Theorem 1 gains for these weights (raises DesignError when they are not allowed)."""
        n = 2 if arm is None else arm.n_dof
        return hjb_design(self.Q11, self.Q12, self.Q22, n=n)

    def _errors(self, result):
        e = result.error
        de = result.error_rate
        d = self.design(result.plant)
        r = de + e @ d.Lam.T
        return e, r, d

    def _z_weights(self, result):
        """``V = 1/2 e^T K e + 1/2 r^T M(q) r`` (27) on the nominal plant, and ``L(z, u*)``."""
        e, r, d = self._errors(result)
        M = mass_matrices(result.plant, result.q[:, 1])
        V = 0.5 * np.einsum("ti,ij,tj->t", e, d.K, e) + 0.5 * np.einsum("ti,tij,tj->t", r, M, r)
        z = np.hstack([e, r])
        cost_rate = 0.5 * np.einsum("ti,ij,tj->t", z, d.Q, z) + 0.5 * np.einsum("ti,ij,tj->t", r, d.Rinv, r)
        return V, cost_rate, d


@register_controller
class OCTC(_HJBWeights):
    """Optimal computed-torque controller, eq. (34): ``tau = h_hat(x) + R^-1 r``.

    Parameters
    ----------
    Q11, Q12, Q22 : weight blocks (Theorem 1); ``Lam`` and ``R^-1 = Q22`` follow from them.
    model : TwoLinkArm, optional
        The controller's arm; default the plant itself.
    drop_gravity_term : bool
        Leave the link-1 gravity term ``(m1 + m2) g a1 cos q1`` out of ``h`` (Fig. 4a).
    model_friction : bool
        Include the model's viscous and Coulomb friction in ``h``.
    model_disturbance : bool
        Include a known disturbance ``tau_d,i = a_i sin(omega_i t + phase_i)`` in ``h``; the
        default values are eq. (57), ``tau_d = [8 sin 2t, 8 cos 2t]`` N m.
    disturbance_amplitude, disturbance_omega, disturbance_phase : (2,) floats
        N m, rad/s, rad.

    Notes
    -----
    ``diagnostics(result)`` gives ``lyapunov_V`` (27) on the nominal plant, ``cost_rate``
    ``L(z, u*)`` of (37) (``dV/dt = -cost_rate`` under an exact model), and the Theorem 2 bound
    ``lyapunov_V_bound = V(0) exp(-lambda_min(Q) t / p_max)``.
    """

    units: ClassVar[dict[str, str]] = {"model": "-", "drop_gravity_term": "-", "model_friction": "-",
        "model_disturbance": "-", "disturbance_amplitude": "N m", "disturbance_omega": "rad/s",
        "disturbance_phase": "rad"}

    type: Literal["kim_lewis_octc"] = "kim_lewis_octc"
    diagnostic_units: ClassVar[dict[str, str]] = {"lyapunov_V": "j", "cost_rate": "w", "lyapunov_V_bound": "j"}
    kernel = octc_step
    model: TwoLinkArm | None = None
    drop_gravity_term: bool = False
    model_friction: bool = False
    model_disturbance: bool = False
    disturbance_amplitude: Vector = (8.0, 8.0)
    disturbance_omega: Vector = (2.0, 2.0)
    disturbance_phase: Vector = (0.0, math.pi / 2)

    def parameters(self, arm) -> np.ndarray:
        if arm.n_dof != 2:
            raise ConfigError(f"kim_lewis_octc is written for the two-link arm; got {arm.n_dof} joints")
        d = self.design(arm)
        model = arm if self.model is None else self.model
        for name in ("disturbance_amplitude", "disturbance_omega", "disturbance_phase"):
            if len(getattr(self, name)) != 2:
                raise ConfigError(f"controller.{name} needs one value per joint (2); got {list(getattr(self, name))}")
        dist = np.column_stack([self.disturbance_amplitude, self.disturbance_omega, self.disturbance_phase])
        return OCTC_LAYOUT.pack(model=model.parameters(), lam=d.Lam, rinv=d.Rinv,
                                drop_gravity=float(self.drop_gravity_term), friction=float(self.model_friction),
                                disturbance=float(self.model_disturbance), dist=dist)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        V, cost_rate, d = self._z_weights(result)
        # global bound of P = blkdiag(K, M) over q2 (M depends on q2 only)
        eigM = np.linalg.eigvalsh(mass_matrices(result.plant, np.linspace(-np.pi, np.pi, 721)))
        p_max = max(float(d.eig_K[-1]), float(eigM[:, -1].max()))
        bound = V[0] * np.exp(-d.lambda_min_Q * (result.t - result.t[0]) / p_max)
        return {"lyapunov_V": V, "cost_rate": cost_rate, "lyapunov_V_bound": bound}


# ---------------------------------------------------------------------------------- CMAC
# cp: Lam, R^-1 (row-major), the gains, the CMAC's shape code, normalisation flag and cell count,
# the fast-path code (FAST_*) and the partition table of neuroarm.approximators.cmac.features_into;
# on the shared-exponential path the table is followed by four rows (c_mid, 1/s^2, 2 h/s^2,
# exp(-h^2/s^2)), one per input (see _factors_4x3)
CMAC_LAYOUT = Layout(lam=(2, 2), rinv=(2, 2), gamma=(), kappa=(), kz=(), delta=(), shape=(), normalize=(),
                     n_cells=(), fast=(), table=None)
(_C_LAM, _C_RINV, _C_GAMMA, _C_KAPPA, _C_KZ, _C_DELTA, _C_SHAPE, _C_NORM, _C_NCELLS, _C_FAST,
 _C_TABLE) = CMAC_LAYOUT.offsets(*CMAC_LAYOUT.names)
_W0 = 4  # first weight in the full state x = [q, qd, W]
FAST_NONE, FAST_4X3, FAST_4X3_GAUSS = 0, 1, 2
"""Fast-path codes: the general in-place Kronecker path; four inputs of three fields, not
normalised (the paper's CMAC); the same with Gaussian fields on equally spaced centres of one
width per input, which share their exponentials."""
_C_GAUSS = _C_TABLE + 1 + 4 * 8  # after the 4 x 3 partition table: n_in, then (source, 3, c, s) x 4
_EXP_ARG_MAX = 700.0  # exp(-700) is a normal double and exp(700) finite


@kernel
def _factors_4x3(cp, shape, fast, x, ref, out, base):
    """The 12 one-dimensional factors of a four-input, three-field CMAC into
    ``out[base + 3 i + b]`` (input i, field b).

    On the shared-exponential path (``fast == FAST_4X3_GAUSS``: centres ``c - h, c, c + h`` and
    one width ``s`` per input) ``mu = exp(-(d +- h)^2 / s^2) = E k Q^(-+1)`` with ``d = x - c``,
    ``E = exp(-d^2 / s^2)``, ``Q = exp(2 h d / s^2)``, ``k = exp(-h^2 / s^2)``; the four ``E``
    are taken as one exponential of their exponents' sum and folded into the first input's
    factors (phi is their product), so a call takes 5 exponentials instead of 12.  Inputs so
    far out that an exponent leaves [-700, 700] take the fields one by one.
    """
    gauss = fast == FAST_4X3_GAUSS
    u = 0.0
    v_max = 0.0
    for i in range(4):  # the inputs (parked in the middle slots) and the exponents of Q
        xi = input_value(cp[_C_TABLE + 1 + 8 * i], x, ref)
        out[base + 3 * i + 1] = xi
        if gauss:
            g = _C_GAUSS + 4 * i
            d = xi - cp[g]
            u += d * d * cp[g + 1]
            v = d * cp[g + 2]
            v_max = max(v_max, abs(v))
            out[base + 3 * i] = v
    if gauss and u <= _EXP_ARG_MAX and v_max <= _EXP_ARG_MAX:
        e = math.exp(-u)
        for i in range(4):
            q = math.exp(out[base + 3 * i])
            k = cp[_C_GAUSS + 4 * i + 3]
            m = 1.0
            if i == 0:
                k *= e
                m = e
            out[base + 3 * i] = k / q
            out[base + 3 * i + 1] = m
            out[base + 3 * i + 2] = k * q
    else:
        for i in range(4):
            p = _C_TABLE + 1 + 8 * i
            xi = out[base + 3 * i + 1]
            for b in range(3):
                out[base + 3 * i + b] = field_value(shape, xi, cp[p + 2 + b], cp[p + 5 + b])


@kernel
def _cmac_4x3(cp, shape, fast, x, ref, dx, g1, g2, decay):
    """Unnormalised four-input, three-field CMAC (the paper's): the 12 factors evaluated once
    (:func:`_factors_4x3`), the 81 products by nested loops in Kronecker order, ``W^T phi`` and
    the weight law (45).

    The factors are parked in the last 12 slots of ``dx`` (cells 75-80), which the loop writes
    only after its last read of them (input 4's factors are held in scalars).
    """
    base = _W0 + 2 * 81 - 12
    _factors_4x3(cp, shape, fast, x, ref, dx, base)
    D = (dx[base + 9], dx[base + 10], dx[base + 11])
    y1 = 0.0
    y2 = 0.0
    i = _W0
    for ia in range(3):
        pa = dx[base + ia]
        for ib in range(3):
            pab = pa * dx[base + 3 + ib]
            for ic in range(3):
                pabc = pab * dx[base + 6 + ic]
                for id_ in range(3):
                    phi = pabc * D[id_]
                    w1 = x[i]
                    w2 = x[i + 1]
                    y1 += w1 * phi
                    y2 += w2 * phi
                    dx[i] = g1 * phi - decay * w1
                    dx[i + 1] = g2 * phi - decay * w2
                    i += 2
    return y1, y2


@step_kernel
def cmac_step(cp, t, x, ref, tau, dx):
    """CMAC controller (40), (44) with the weight law (45), W (N_A, 2) row-major in ``x[4:]``.

    The features are formed in place in the odd slots ``dx[4 + 2 k + 1]`` (which then receive
    dW[k, 1]), so nothing is allocated.
    """
    e1 = ref[0] - x[0]
    e2 = ref[1] - x[1]
    de1 = ref[2] - x[2]
    de2 = ref[3] - x[3]
    r1 = de1 + cp[_C_LAM] * e1 + cp[_C_LAM + 1] * e2
    r2 = de2 + cp[_C_LAM + 2] * e1 + cp[_C_LAM + 3] * e2
    nr = math.sqrt(r1 * r1 + r2 * r2)
    nz = math.sqrt(e1 * e1 + e2 * e2 + nr * nr)
    gamma = cp[_C_GAMMA]
    decay = gamma * cp[_C_KAPPA] * nz
    g1 = gamma * r1
    g2 = gamma * r2
    shape = int(cp[_C_SHAPE])
    fast = int(cp[_C_FAST])
    if fast != FAST_NONE:
        y1, y2 = _cmac_4x3(cp, shape, fast, x, ref, dx, g1, g2, decay)
    else:
        s = features_into(cp, _C_TABLE, shape, x, ref, dx, _W0 + 1, 2)
        scale = 1.0
        if cp[_C_NORM] != 0.0:
            scale = 1.0 / s if s > 0.0 else 0.0
        y1 = 0.0
        y2 = 0.0
        n_cells = int(cp[_C_NCELLS])
        for k in range(n_cells):
            i = _W0 + 2 * k
            phi = dx[i + 1] * scale
            w1 = x[i]
            w2 = x[i + 1]
            y1 += w1 * phi
            y2 += w2 * phi
            dx[i] = g1 * phi - decay * w1  # (45): Gamma (phi r^T - kappa ||z|| W)
            dx[i + 1] = g2 * phi - decay * w2
    kz = cp[_C_KZ]
    v1 = 0.0
    v2 = 0.0
    if kz != 0.0:
        den = nr + cp[_C_DELTA]
        if den > 0.0:
            v1 = kz * r1 / den  # -v of (44), boundary layer delta
            v2 = kz * r2 / den
    tau[0] = y1 + cp[_C_RINV] * r1 + cp[_C_RINV + 1] * r2 + v1
    tau[1] = y2 + cp[_C_RINV + 2] * r1 + cp[_C_RINV + 3] * r2 + v2


_SOURCES = {
    "q": 0, "qd": 2, "e": SOURCE_ERROR + 0, "de": SOURCE_ERROR + 2,
    "q_d": SOURCE_REF + 0, "qd_d": SOURCE_REF + 2, "qdd_d": SOURCE_REF + 4,
}


@register_controller
class CMACController(_HJBWeights):
    """CMAC neural-network controller, eqs. (40), (44), (45).

    ``tau = W^T phi(x) + R^-1 r + k_z r / (||r|| + delta)``,
    ``dW/dt = gamma (phi(x) r^T - kappa ||z|| W)`` (``Gamma = gamma I``).

    Parameters
    ----------
    Q11, Q12, Q22 : weight blocks (Theorem 1), default design D1.
    cmac : CMAC
        Receptive fields; default four Gaussian inputs of three fields (81 cells).
    inputs : list of {"q", "qd", "e", "de", "q_d", "qd_d", "qdd_d"}
        Signals fed to the CMAC, two entries each (one per joint), in order; default
        ``["q", "qd"]``, the paper's ``x = [q1, q2, qd1, qd2]``.
    gamma : float
        Learning rate ``Gamma = gamma I`` (8000 in the paper); 0 freezes the weights.
    kappa : float
        Weight-decay gain of (45) (1e-4 in the paper).
    kz : float
        Robust gain of (44), N m; 0 disables the term.
    delta : float
        Boundary layer of ``r / (||r|| + delta)``, rad/s; 0 gives the discontinuous ``r / ||r||``.

    Notes
    -----
    The weights ``W`` (N_A, 2) are controller state: ``xc = vec(W)`` row-major, ``W[k, j] = xc[2 k + j]``.
    ``diagnostics(result)`` gives ``norm_W`` (Frobenius) and ``lyapunov_L`` (46) with the
    ideal weights taken as ``W := 0``: ``1/2 z^T P z + ||W_hat||_F^2 / (2 gamma)``.
    """

    units: ClassVar[dict[str, str]] = {"cmac": "-", "inputs": "-", "gamma": "N m/rad", "kappa": "per law",
        "kz": "N m", "delta": "rad/s"}

    type: Literal["kim_lewis_cmac"] = "kim_lewis_cmac"
    diagnostic_units: ClassVar[dict[str, str]] = {"norm_W": "nm", "lyapunov_L": "j", "lyapunov_V": "j",
                                                  "cost_rate": "w"}
    kernel = cmac_step
    inline_kernel = False  # 81 cells: a call per stage is nothing next to the work, and compiles 4x faster
    diagnostics_from_norms = True  # L needs sum(W^2) = |W|^2, W the whole state
    cmac: CMAC = Field(default_factory=CMAC)
    inputs: list[Literal["q", "qd", "e", "de", "q_d", "qd_d", "qdd_d"]] = ["q", "qd"]
    gamma: float = Field(default=8000.0, ge=0)
    kappa: float = Field(default=1e-4, ge=0)
    kz: float = Field(default=8.0, ge=0)
    delta: float = Field(default=0.01, ge=0)

    def _sources(self) -> list[int]:
        src = []
        for name in self.inputs:
            src += [_SOURCES[name], _SOURCES[name] + 1]
        if len(src) != self.cmac.n_inputs:
            raise ConfigError(f"controller.inputs {self.inputs} give {len(src)} CMAC inputs but controller.cmac "
                              f"has {self.cmac.n_inputs} (one partition per input)")
        return src

    def n_states(self, arm) -> int:
        return self.cmac.n_cells * arm.n_dof

    def _fast_path(self) -> int:
        """FAST_4X3_GAUSS, FAST_4X3 or FAST_NONE for this CMAC."""
        if self.cmac.partitions != (3, 3, 3, 3) or self.cmac.normalize:
            return FAST_NONE
        if self.cmac.shape == "gaussian" and all(
                c[2] - c[1] == c[1] - c[0] and w[0] == w[1] == w[2]
                for c, w in zip(self.cmac.centers, self.cmac.width_lists())):
            return FAST_4X3_GAUSS
        return FAST_4X3

    def _table(self, fast: int) -> np.ndarray:
        """The partition table, followed on the shared-exponential path by one row per input:
        the middle centre ``c``, ``1/s^2``, ``2 h/s^2`` and ``exp(-h^2/s^2)``, h the spacing."""
        table = self.cmac.table(self._sources())
        if fast != FAST_4X3_GAUSS:
            return table
        rows = []
        for c, w in zip(self.cmac.centers, self.cmac.width_lists()):
            h, inv_s2 = float(c[1] - c[0]), 1.0 / (float(w[0]) * float(w[0]))
            rows.append([float(c[1]), inv_s2, 2.0 * h * inv_s2, math.exp(-h * h * inv_s2)])
        return np.concatenate([table, np.ravel(rows)])

    def parameters(self, arm) -> np.ndarray:
        if arm.n_dof != 2:
            raise ConfigError(f"kim_lewis_cmac is written for the two-link arm; got {arm.n_dof} joints")
        d = self.design(arm)
        fast = self._fast_path()
        return CMAC_LAYOUT.pack(lam=d.Lam, rinv=d.Rinv, gamma=self.gamma, kappa=self.kappa, kz=self.kz,
                                delta=self.delta, shape=self.cmac.shape_code, normalize=float(self.cmac.normalize),
                                n_cells=self.cmac.n_cells, fast=float(fast), table=self._table(fast))

    def state_blocks(self, arm) -> dict[str, tuple[slice, tuple[int, ...]]]:
        n = self.n_states(arm)
        return {"W": (slice(0, n), (self.cmac.n_cells, arm.n_dof))}

    def weights(self, result) -> np.ndarray:
        """``W_hat(t)``, shape (N, N_A, 2)."""
        xc = result.require_states("the CMAC weights W(t)")
        return xc.reshape(len(result.t), self.cmac.n_cells, result.plant.n_dof)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        out = super().diagnostics(result)
        V, cost_rate, d = self._z_weights(result)
        wsq = out["norm_W"] ** 2  # W is the whole controller state
        L = V + (0.5 * wsq / self.gamma if self.gamma > 0 else 0.0)
        out.update({"lyapunov_L": L, "lyapunov_V": V, "cost_rate": cost_rate})
        return out

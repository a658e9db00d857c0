"""Kim & Lewis (2000) for any serial arm: the OCTC and the CMAC controller with n joints.

Errors ``e = q_d - q``, ``de = qd_d - qd`` (9), ``r = de + Lam e`` (10), ``z = [e, r]``; the
gains ``K, Lam, R`` come from the weights ``Q11, Q12, Q22`` by Theorem 1 with n x n blocks
(:func:`neuroarm.controllers.hjb_design.hjb_design`; a scalar weight means that multiple of
``I_n``, a vector a diagonal).  The two-link kernels of :mod:`neuroarm.controllers.kim_lewis`
stay the fast path of the paper's arm.

* :class:`OCTCSerial` (``type = "octc_n"``), eq. (34): ``tau = h_hat(x) + R^-1 r`` with the
  robot function (12) on the controller's model of the arm (its ``model``, which may differ
  from the plant in inertias, payload, friction and gravity), compiled per chain
  (:mod:`neuroarm.controllers.octc_chain`).
* :class:`CMACSerial` (``type = "cmac_n"``), eqs. (40), (44), (45):
  ``tau = W^T phi(x) + R^-1 r + k_z r / (||r|| + delta)``,
  ``dW/dt = Gamma (phi r^T - kappa ||z|| W)``, one compiled kernel for every joint count.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from neuroarm._jit import step_kernel
from neuroarm.approximators.cmac import CMAC, SOURCE_ERROR, SOURCE_REF, features_into
from neuroarm.config import Vector, per_joint
from neuroarm.controllers.base import register_controller
from neuroarm.controllers.kim_lewis import _HJBWeights
from neuroarm.controllers.octc_chain import octc_layout, octc_module
from neuroarm.errors import ConfigError
from neuroarm.layout import Layout
from neuroarm.plants.serial import SerialArm, _rebuild, bound_class, parameter_layout


def _base(cls):
    return next(c for c in cls.__mro__ if c.__dict__.get("_bound_tag", "unbound") is None)


def _lyapunov(controller, result):
    """``V = 1/2 e^T K e + 1/2 r^T M(q) r`` (27) on the plant of ``result``, the cost rate
    ``L(z, u*)`` of (37) and the design."""
    e, de = result.error, result.error_rate
    d = controller.design(result.plant)
    r = de + e @ d.Lam.T
    M = np.array([result.plant.mass_matrix(q) for q in result.q])
    V = 0.5 * np.einsum("ti,ij,tj->t", e, d.K, e) + 0.5 * np.einsum("ti,tij,tj->t", r, M, r)
    z = np.hstack([e, r])
    cost_rate = 0.5 * np.einsum("ti,ij,tj->t", z, d.Q, z) + 0.5 * np.einsum("ti,ij,tj->t", r, d.Rinv, r)
    return V, cost_rate, d, M


# ---------------------------------------------------------------------------------- OCTC
@register_controller
class OCTCSerial(_HJBWeights):
    """Optimal computed-torque controller (Kim & Lewis 2000, eq. 34) for a serial arm of n joints.

    ``tau = h_hat(x) + R^-1 r`` with ``h`` of (12) evaluated on ``model``:
    ``h = M (qdd_d + Lam de) + V_m (qd_d + Lam e) + F_v qd + f_c(qd) + g + tau_d``, ``V_m`` the
    Christoffel factorisation (so ``dM/dt - 2 V_m`` is skew, Property 2, and Theorem 2 holds).

    Parameters
    ----------
    Q11, Q12, Q22 : float, (n,) or (n, n)
        Weights of the cost (21)-(22); ``K = -Q12``, ``Lam`` from (32), ``R^-1 = Q22``.
        Default design D1 (``Lam = 5 I``, ``R^-1 = 30 I``).
    model : SerialArm, optional
        The controller's arm, with the plant's kinematics; a scenario without one uses the
        plant as built (:meth:`bind`).
    model_gravity : bool
        Include the model's gravity torque in ``h``.
    model_friction : bool
        Include the model's viscous and Coulomb friction in ``h``.
    model_disturbance : bool
        Include a known disturbance ``tau_d,i = a_i sin(omega_i t + phase_i)`` in ``h``.
    disturbance_amplitude, disturbance_omega, disturbance_phase : float or (n,) floats
        N m, rad/s, rad.

    Notes
    -----
    At n = 2 on the ``lewis-2link`` URDF this is :class:`~neuroarm.controllers.kim_lewis.OCTC`
    (the same law and design, the arithmetic in another order).  ``diagnostics(result)`` gives
    ``lyapunov_V`` (27) with the plant's ``M(q)`` and ``cost_rate``, ``L(z, u*)`` of (37).
    """

    units: ClassVar[dict[str, str]] = {"model": "-", "model_gravity": "-", "model_friction": "-",
        "model_disturbance": "-", "disturbance_amplitude": "N m", "disturbance_omega": "rad/s",
        "disturbance_phase": "rad"}

    type: Literal["octc_n"] = "octc_n"
    diagnostic_units: ClassVar[dict[str, str]] = {"lyapunov_V": "j", "cost_rate": "w"}
    model: SerialArm | None = None
    model_gravity: bool = True
    model_friction: bool = False
    model_disturbance: bool = False
    disturbance_amplitude: float | Vector = 0.0
    disturbance_omega: float | Vector = 0.0
    disturbance_phase: float | Vector = 0.0
    kernel: ClassVar[Any] = None
    _bound_tag: ClassVar[str | None] = None

    @model_validator(mode="after")
    def _bind_law(self):
        if self.model is not None:
            mod = octc_module(self.model)
            tag = mod.__name__
            if type(self)._bound_tag != tag:
                object.__setattr__(self, "__class__", bound_class(_base(type(self)), tag, kernel=mod.octc_n_step))
        return self

    def __reduce__(self):
        base = _base(type(self))
        return _rebuild, ((base.__module__, base.__qualname__), self.model_dump(by_alias=True))

    def bind(self, arm: SerialArm):
        """This controller with ``model`` the plant ``arm`` (an exact model) when it has none."""
        if self.model is not None:
            return self
        return _base(type(self)).model_validate({**self.model_dump(by_alias=True, exclude={"model"}), "model": arm})

    def _model(self, arm) -> SerialArm:
        if not isinstance(arm, SerialArm):
            raise ConfigError(f"controller.type {self.type!r} needs a serial arm (plant type 'urdf'); got "
                              f"{type(arm).__name__} (use kim_lewis_octc for the two-link presets)")
        if self.model is None:
            raise ConfigError(f"controller {self.type!r} has no model of the arm; give controller.model or use "
                              f".bind(plant)")
        c, m = arm.chain, self.model.chain
        same = (c.n_dof == m.n_dof and all(np.array_equal(getattr(c, a), getattr(m, a)) for a in
                                           ("joint_type", "rotation", "translation", "tip_rotation", "tip_translation")))
        if not same:
            raise ConfigError(f"controller.model: the controller's arm ({m.name}, {m.base_link} -> {m.tip_link}) must have "
                              f"the plant's kinematics ({c.name}, {c.base_link} -> {c.tip_link}); only inertias, payload, "
                              f"friction and gravity may differ")
        return self.model

    def parameters(self, arm) -> np.ndarray:
        model = self._model(arm)
        n = arm.n_dof
        d = self.design(arm)
        pp = model.parameters()
        lay = parameter_layout(n)
        for field, keep in (("gravity", self.model_gravity), ("fv", self.model_friction), ("fc", self.model_friction)):
            if not keep:
                pp[lay.slice(field)] = 0.0
        dist = np.column_stack([per_joint(getattr(self, f"disturbance_{k}"), n, f"controller.disturbance_{k}")
                                for k in ("amplitude", "omega", "phase")])
        return octc_layout(n).pack(model=pp, lam=d.Lam, rinv=d.Rinv, disturbance=float(self.model_disturbance),
                                   dist=dist)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        V, cost_rate, _, _ = _lyapunov(self, result)
        return {"lyapunov_V": V, "cost_rate": cost_rate}


# ---------------------------------------------------------------------------------- CMAC
# cp: the gains, the CMAC's shape code and normalisation flag, the number of input groups and
# of cells, then a tail: Lam and R^-1 (n x n, row-major), per group the offset in cp of its
# partition table and its first cell, and the tables (neuroarm.approximators.cmac.features_into)
CMAC_N_LAYOUT = Layout(gamma=(), kappa=(), kz=(), delta=(), shape=(), normalize=(), n_groups=(), n_cells=(),
                       joint=None)
_G, _KAPPA, _KZ, _DELTA, _SHAPE, _NORM, _NGROUPS, _NCELLS, _JOINT = CMAC_N_LAYOUT.offsets(*CMAC_N_LAYOUT.names)
MAX_STATES = 2_000_000
"""Largest weight count a CMAC controller may have (16 MB of state)."""


@step_kernel
def _filtered_error(cp, x, ref, n, i):
    """``r_i = de_i + sum_j Lam_ij e_j`` (10)."""
    r = ref[n + i] - x[n + i]
    for j in range(n):
        r += cp[_JOINT + i * n + j] * (ref[j] - x[j])
    return r


@step_kernel
def cmac_n_step(cp, t, x, ref, tau, dx):
    """CMAC controller (40), (44) with the weight law (45) for n joints; ``W`` (N_A, n)
    row-major in ``x[2n:]``.

    The features of cell k are formed in place in the slot ``dx[2n + k n + n - 1]`` (which then
    receives dW[k, n - 1], the last one written), so nothing is allocated.
    """
    n = tau.shape[0]
    w0 = 2 * n
    ne2 = 0.0
    nr2 = 0.0
    for i in range(n):
        e = ref[i] - x[i]
        ne2 += e * e
        r = _filtered_error(cp, x, ref, n, i)
        nr2 += r * r
    nr = math.sqrt(nr2)
    nz = math.sqrt(ne2 + nr * nr)
    gamma = cp[_G]
    decay = gamma * cp[_KAPPA] * nz
    shape = int(cp[_SHAPE])
    n_groups = int(cp[_NGROUPS])
    heads = _JOINT + 2 * n * n
    for grp in range(n_groups):
        off = w0 + int(cp[heads + n_groups + grp]) * n + n - 1
        s = features_into(cp, int(cp[heads + grp]), shape, x, ref, dx, off, n)
        if cp[_NORM] != 0.0:
            end = w0 + (int(cp[heads + n_groups + grp + 1]) if grp + 1 < n_groups else int(cp[_NCELLS])) * n
            scale = 1.0 / s if s > 0.0 else 0.0
            for i in range(off, end, n):
                dx[i] *= scale
    n_cells = int(cp[_NCELLS])
    for j in range(n):
        g = gamma * _filtered_error(cp, x, ref, n, j)
        y = 0.0
        for k in range(n_cells):
            i = w0 + k * n
            phi = dx[i + n - 1]
            w = x[i + j]
            y += w * phi
            dx[i + j] = g * phi - decay * w  # (45): Gamma (phi r^T - kappa ||z|| W)
        tau[j] = y
    kz = cp[_KZ]
    den = nr + cp[_DELTA]
    robust = kz / den if kz != 0.0 and den > 0.0 else 0.0  # -v of (44), boundary layer delta
    for i in range(n):
        for j in range(n):
            tau[i] += cp[_JOINT + n * n + i * n + j] * _filtered_error(cp, x, ref, n, j)
        if robust != 0.0:
            tau[i] += robust * _filtered_error(cp, x, ref, n, i)


_SIGNALS = ("q", "qd", "e", "de", "q_d", "qd_d", "qdd_d")


def _source(name: str, n: int, joint: int) -> int:
    """Input source code (:func:`neuroarm.approximators.cmac.input_value`) of joint ``joint``'s signal."""
    base = {"q": 0, "qd": n, "e": SOURCE_ERROR, "de": SOURCE_ERROR + n, "q_d": SOURCE_REF,
            "qd_d": SOURCE_REF + n, "qdd_d": SOURCE_REF + 2 * n}[name]
    return base + joint


@register_controller
class CMACSerial(_HJBWeights):
    """CMAC neural-network controller (Kim & Lewis 2000, eqs. 40, 44, 45) for n joints.

    ``tau = W^T phi(x) + R^-1 r + k_z r / (||r|| + delta)``,
    ``dW/dt = gamma (phi(x) r^T - kappa ||z|| W)``, the weights integrated with the arm.

    The association space.  Albus's CMAC (Albus 1975, "A new approach to manipulator control:
    the cerebellar model articulation controller", J. Dyn. Sys. Meas. Control 97) and Kim &
    Lewis's (3) take every product of one receptive field per input: with three fields on each
    of the 2n inputs ``[q, qd]`` that is ``3^(2n)`` cells (531,441 for six joints, 4.8 million
    for seven), which is what Miller, Glanz & Kraft (1990, "CMAC: an associative neural network
    alternative to backpropagation", Proc. IEEE 78(10)) address by hashing the cells into a
    smaller table.  Here instead, with ``grouping = "per_joint"`` (the default), the arm's
    function is approximated as a sum of one CMAC per joint over that joint's own signals,
    ``h(x) ~ sum_i W_i^T phi_i(q_i, qd_i)``: ``phi = [phi_1, ..., phi_n]`` has ``n prod N_i``
    cells (27 for 3 joints, 63 for 7 with 3 x 3 fields), no hash collisions, and the law is
    still linear in the weights with bounded features, so the weight-tuning law (45), the
    robustifying term (44) and the UUB argument of Theorem 3 carry over unchanged (the
    couplings an additive model cannot represent go into the reconstruction error
    ``epsilon``, which ``k_z`` and the ``R^-1 r`` loop absorb).  ``grouping = "full"`` is the
    paper's single grid over all inputs (at n = 2 exactly :class:`~neuroarm.controllers.
    kim_lewis.CMACController`); it is refused beyond :data:`MAX_STATES` weights.

    Parameters
    ----------
    Q11, Q12, Q22 : float, (n,) or (n, n)
        Theorem 1 weights, default design D1 (``Lam = 5 I``, ``R^-1 = 30 I``).
    grouping : {"per_joint", "full"}
        One CMAC per joint, or one over every joint's inputs.
    cmac : CMAC or list of CMAC, optional
        Receptive fields: of one joint's CMAC (``len(inputs)`` inputs; a list gives one per
        joint), or of the full grid (``n len(inputs)`` inputs, signal-major:
        ``q_1 .. q_n, qd_1 .. qd_n``).  Default three Gaussian fields at ``{-1, 0, 1}`` of
        width 1 on every input, not normalised (the paper's).  ``normalize`` divides each
        group's features by their sum.
    inputs : list of {"q", "qd", "e", "de", "q_d", "qd_d", "qdd_d"}
        Signals fed to the CMACs, default ``["q", "qd"]``.
    gamma, kappa : float
        ``Gamma = gamma I`` and the weight decay of (45).
    kz, delta : float
        Robust gain of (44), N m, and its boundary layer, rad/s.

    Notes
    -----
    ``xc = vec(W)`` row-major, ``W[k, j] = xc[k n + j]``, the cells of joint 1's CMAC first.
    ``diagnostics(result)``: ``norm_W``, ``lyapunov_L = 1/2 z^T P z + ||W||_F^2 / (2 gamma)``
    (46) with the ideal weights taken as 0, ``lyapunov_V``, ``cost_rate``.
    """

    units: ClassVar[dict[str, str]] = {"grouping": "-", "cmac": "-", "inputs": "-", "gamma": "N m/rad",
        "kappa": "per law", "kz": "N m", "delta": "rad/s"}

    type: Literal["cmac_n"] = "cmac_n"
    diagnostic_units: ClassVar[dict[str, str]] = {"norm_W": "nm", "lyapunov_L": "j", "lyapunov_V": "j",
                                                  "cost_rate": "w"}
    inline_kernel = False
    diagnostics_from_norms = True  # L needs sum(W^2) = |W|^2, W the whole state
    grouping: Literal["per_joint", "full"] = "per_joint"
    cmac: CMAC | list[CMAC] | None = None
    inputs: list[Literal["q", "qd", "e", "de", "q_d", "qd_d", "qdd_d"]] = ["q", "qd"]
    gamma: float = Field(default=8000.0, ge=0)
    kappa: float = Field(default=1e-4, ge=0)
    kz: float = Field(default=8.0, ge=0)
    delta: float = Field(default=0.01, ge=0)
    kernel = cmac_n_step

    def groups(self, n: int) -> list[tuple[CMAC, list[int]]]:
        """The CMACs and their input source codes, one per group (joint, or one for the full grid)."""
        if self.grouping == "full":
            sources = [_source(s, n, j) for s in self.inputs for j in range(n)]
            cmacs = [self.cmac if self.cmac is not None else CMAC(centers=[(-1.0, 0.0, 1.0)] * len(sources))]
            if isinstance(cmacs[0], list):
                raise ConfigError("controller.cmac: grouping = 'full' takes one CMAC, not a list")
            groups = [(cmacs[0], sources)]
        else:
            default = CMAC(centers=[(-1.0, 0.0, 1.0)] * len(self.inputs))
            cm = self.cmac if self.cmac is not None else default
            cmacs = cm if isinstance(cm, list) else [cm] * n
            if len(cmacs) != n:
                raise ConfigError(f"controller.cmac: a list needs one CMAC per joint ({n}); got {len(cmacs)}")
            groups = [(c, [_source(s, n, j) for s in self.inputs]) for j, c in enumerate(cmacs)]
        for c, src in groups:
            if c.n_inputs != len(src):
                raise ConfigError(f"controller.cmac has {c.n_inputs} inputs but controller.inputs {self.inputs} give "
                                  f"{len(src)} per {'grid' if self.grouping == 'full' else 'joint'} (one partition "
                                  f"per input)")
        if len({c.shape for c, _ in groups}) > 1 or len({c.normalize for c, _ in groups}) > 1:
            raise ConfigError("controller.cmac: every joint's CMAC needs the same shape and normalize")
        return groups

    def n_cells(self, n: int) -> int:
        return sum(c.n_cells for c, _ in self.groups(n))

    def n_states(self, arm) -> int:
        states = self.n_cells(arm.n_dof) * arm.n_dof
        if states > MAX_STATES:
            raise ConfigError(f"controller.grouping = {self.grouping!r} gives {states} CMAC weights for {arm.n_dof} "
                              f"joints (the full grid grows as N^(2n)); use grouping = 'per_joint' or fewer fields")
        return states

    def parameters(self, arm) -> np.ndarray:
        n = arm.n_dof
        self.n_states(arm)
        d = self.design(arm)
        groups = self.groups(n)
        tables = [c.table(src) for c, src in groups]
        head = _JOINT + 2 * n * n + 2 * len(groups)
        tab_off = head + np.concatenate([[0], np.cumsum([t.size for t in tables])[:-1]])
        cell_off = np.concatenate([[0], np.cumsum([c.n_cells for c, _ in groups])[:-1]])
        tail = np.concatenate([d.Lam.ravel(), d.Rinv.ravel(), tab_off, cell_off, *tables])
        c0 = groups[0][0]
        return CMAC_N_LAYOUT.pack(gamma=self.gamma, kappa=self.kappa, kz=self.kz, delta=self.delta,
                                  shape=c0.shape_code, normalize=float(c0.normalize), n_groups=len(groups),
                                  n_cells=self.n_cells(n), joint=tail)

    def state_blocks(self, arm) -> dict[str, tuple[slice, tuple[int, ...]]]:
        n = self.n_states(arm)
        return {"W": (slice(0, n), (self.n_cells(arm.n_dof), arm.n_dof))}

    def features(self, arm, x, ref) -> np.ndarray:
        """``phi`` (N_A,) at the state ``x`` (2n,) and reference ``ref`` (3n,), from the CMACs' numpy form."""
        from neuroarm.approximators.cmac import input_value

        parts = []
        for c, src in self.groups(arm.n_dof):
            parts.append(c.features(np.array([input_value(s, x, ref) for s in src])))
        return np.concatenate(parts)

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        out = super().diagnostics(result)
        V, cost_rate, _, _ = _lyapunov(self, result)
        wsq = out["norm_W"] ** 2  # W is the whole controller state
        out.update({"lyapunov_L": V + (0.5 * wsq / self.gamma if self.gamma > 0 else 0.0), "lyapunov_V": V,
                    "cost_rate": cost_rate})
        return out

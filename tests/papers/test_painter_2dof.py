"""Acceptance checks K1-K23 of the painter-2dof specification (section 11).

Reference runs follow spec section 9: parameter set 4.2, ic = rest, saturation on; sets S and T
with RK4 at 0.2 ms, set P (stiff) with LSODA (rtol 1e-6, atol 1e-8, max_step 1 ms).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from neuroarm.controllers import FATAdaptive, LewisNN, ComputedTorque, PD
from neuroarm.controllers import fat as fatmod
from neuroarm.controllers import lewis_nn as nnmod
from neuroarm.controllers.painter_gains import painter_controller
from neuroarm.errors import ConfigError, KinematicsError
from neuroarm.kinematics import kernels as kk
from neuroarm.kinematics.two_link import forward_kinematics, inverse_kinematics, jacobian, jacobian_dot
from neuroarm.plants.two_link import arm_from_preset
from neuroarm.references.models import JointSinusoid
from neuroarm.scenarios import check_expected, load_scenario, run_scenario, scenario_ids
from neuroarm.sim import simulate

ARM = arm_from_preset("painter-2dof")
FREE = arm_from_preset("painter-2dof", tau_max=None)
E1 = JointSinusoid(offset=(0.0, np.pi / 2), amplitude=0.5, omega=(1.0, 2.0))
E2 = JointSinusoid(offset=(0.0, np.pi / 2), amplitude=0.5, omega=(0.1, 8.0))
L1, L2 = ARM.l1, ARM.l2
RK4 = dict(t_final=10.0, dt=2e-4, save_every=5)
LSODA = dict(t_final=10.0, dt=1e-3, method="lsoda")


def after(result, t0=1.0):
    return result.t >= t0 - 1e-9


def rms_after(result):
    return np.sqrt(np.mean(result.error[after(result)] ** 2, axis=0))


def peak(result, t0=0.0):
    return np.max(np.abs(result.tau_cmd[after(result, t0)]), axis=0)


# ---------------------------------------------------------------- kinematics (K1-K4)
def test_K1_ik_round_trip_both_branches():
    rng = np.random.default_rng(1)
    rho = rng.uniform(abs(L1 - L2) + 1e-6, L1 + L2 - 1e-6, 10_000)
    ang = rng.uniform(-np.pi, np.pi, rho.size)
    p = np.stack([rho * np.cos(ang), rho * np.sin(ang)], axis=1)
    for eps in (1, -1):
        q = inverse_kinematics(L1, L2, p, eps)
        assert np.max(np.linalg.norm(forward_kinematics(L1, L2, q) - p, axis=1)) < 1e-9
        s = np.sin(q[:, 1])
        keep = np.abs(s) > 1e-9
        assert np.all(np.sign(q[keep, 1]) == eps)
    for bad in ([L1 + L2 + 1e-3, 0.0], [0.5 * abs(L1 - L2), 0.0]):
        with pytest.raises(KinematicsError):
            inverse_kinematics(L1, L2, bad, 1)


def test_K2_jacobian_finite_differences_and_determinant():
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in rng.uniform(-np.pi, np.pi, (50, 2)):
        J = jacobian(L1, L2, q)
        fd = np.column_stack([(forward_kinematics(L1, L2, q + h * e) - forward_kinematics(L1, L2, q - h * e)) / (2 * h)
                              for e in np.eye(2)])
        assert np.linalg.norm(J - fd) / np.linalg.norm(J) < 1e-6
        assert abs(np.linalg.det(J) - L1 * L2 * np.sin(q[1])) < 1e-12


def test_K3_jacobian_derivative_along_a_path():
    def q_of(t):
        return np.array([0.3 + 0.5 * np.sin(1.3 * t), 1.2 + 0.4 * np.cos(2.1 * t)])

    def qd_of(t):
        return np.array([0.65 * np.cos(1.3 * t), -0.84 * np.sin(2.1 * t)])

    h = 1e-6
    for t in np.linspace(0, 3, 13):
        lhs = jacobian_dot(L1, L2, q_of(t), qd_of(t)) @ qd_of(t)
        g = lambda s: jacobian(L1, L2, q_of(s)) @ qd_of(t)  # noqa: E731  (qd frozen: d/dt of J only)
        fd = (g(t + h) - g(t - h)) / (2 * h)
        assert np.linalg.norm(lhs - fd) <= 1e-6 * max(np.linalg.norm(lhs), 1e-3)


def test_K4_task_to_joint_mapping():
    out = np.empty(6)
    for t in np.linspace(0, 4, 17):
        p = np.array([0.05 + 0.03 * np.cos(t), 0.17 + 0.02 * np.sin(2 * t)])
        pd = np.array([-0.03 * np.sin(t), 0.04 * np.cos(2 * t)])
        pdd = np.array([-0.03 * np.cos(t), -0.08 * np.sin(2 * t)])
        kk.task_to_joint(L1, L2, 1.0, p[0], p[1], pd[0], pd[1], pdd[0], pdd[1], out)
        q, qd, qdd = out[:2], out[2:4], out[4:]
        J, Jd = jacobian(L1, L2, q), jacobian_dot(L1, L2, q, qd)
        assert np.max(np.abs(J @ qd - pd)) < 1e-9
        assert np.max(np.abs(J @ qdd + Jd @ qd - pdd)) < 1e-9


# ---------------------------------------------------------------- dynamics (K5-K9)
def test_K5_inertia_matrix_table():
    table = {0.0: [[4.0356, 1.0200], [1.0200, 0.4320]], np.pi / 2: [[2.8596, 0.4320], [0.4320, 0.4320]],
             np.pi: [[1.6836, -0.1560], [-0.1560, 0.4320]]}
    eig = {0.0: (1.633e-4, 4.304e-3), np.pi / 2: (3.574e-4, 2.934e-3), np.pi: (4.129e-4, 1.703e-3)}
    for q2, m in table.items():
        M = ARM.mass_matrix([0.0, q2])
        np.testing.assert_allclose(M, np.array(m) * 1e-3, rtol=5e-4, atol=5e-8)
        np.testing.assert_allclose(np.linalg.eigvalsh(M), eig[q2], rtol=5e-4)
    for q2 in np.linspace(-np.pi, np.pi, 73):
        M = ARM.mass_matrix([0.0, q2])
        assert np.array_equal(M, M.T) and np.linalg.eigvalsh(M)[0] > 0
    assert abs(ARM.m2 * ARM.l1 * ARM.lc2 - 5.88e-4) < 1e-9


def test_K6_skew_symmetry():
    rng = np.random.default_rng(6)
    h = 1e-5  # central difference: truncation ~3e-13, round-off ~1e-14 on entries of 1e-3
    for _ in range(100):
        q, qd, x = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 2)
        Md = (ARM.mass_matrix(q + h * qd) - ARM.mass_matrix(q - h * qd)) / (2 * h)
        assert abs(x @ (Md - 2 * ARM.coriolis_matrix(q, qd)) @ x) < 1e-12
        assert abs(x @ (ARM.mass_matrix_dot(q, qd) - 2 * ARM.coriolis_matrix(q, qd)) @ x) < 1e-15


def test_K7_energy_conservation():
    r = simulate(FREE, PD(kp=0.0, kd=0.0), E1, t_final=10.0, dt=1e-4, q0=[0.3, 1.0], qd0=[2.0, -3.0], save_every=100)
    ke = np.array([0.5 * qd @ FREE.mass_matrix(q) @ qd for q, qd in zip(r.q, r.qd)])
    assert np.max(np.abs(ke / ke[0] - 1)) < 1e-8


def test_K8_open_loop_inverse_dynamics():
    q0, qd0, _ = E2.evaluate(0.0, FREE)
    ctrl = ComputedTorque(kp=0.0, kd=0.0)  # tau = M qdd_d + C qd + g: on the trajectory, the ID torque
    r = simulate(FREE, ctrl, E2, t_final=5.0, dt=2e-4, q0=q0[0], qd0=qd0[0], save_every=10)
    assert np.max(np.abs(r.error)) < 1e-8


def inverse_dynamics_torque(arm, ref, t):
    """tau_ID = M(q_d) qdd_d + C(q_d, qd_d) qd_d (spec 3.5; G = 0 in the horizontal plane), (N, 2)."""
    q, qd, qdd = ref.evaluate(t, arm)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    m2, l1, lc2 = arm.m2, arm.l1, arm.lc2
    m11 = arm.m1 * arm.lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * c2) + arm.I1 + arm.I2
    m12 = m2 * (lc2 ** 2 + l1 * lc2 * c2) + arm.I2
    m22 = m2 * lc2 ** 2 + arm.I2
    h = -m2 * l1 * lc2 * s2
    t1 = m11 * qdd[:, 0] + m12 * qdd[:, 1] + h * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2)
    t2 = m12 * qdd[:, 0] + m22 * qdd[:, 1] - h * qd[:, 0] ** 2
    return np.stack([t1, t2], axis=1)


def test_K9_torque_budget():
    q, qd, qdd = E2.evaluate(0.37, ARM)
    M, C = ARM.mass_matrix(q[0]), ARM.coriolis_matrix(q[0], qd[0])
    np.testing.assert_allclose(inverse_dynamics_torque(ARM, E2, 0.37)[0], M @ qdd[0] + C @ qd[0], rtol=1e-12)
    t = np.linspace(0, 63, 63_001)
    for ref, expect in ((E1, (0.0028, 0.0012)), (E2, (0.023, 0.014))):
        tid = np.max(np.abs(inverse_dynamics_torque(ARM, ref, t)), axis=0)
        for v, e in zip(tid, expect):
            assert float(f"{v:.2g}") == e


# ---------------------------------------------------------------- FAT (K10-K15)
def fat_eval(ctrl, arm, t, x, ref):
    cp = ctrl.parameters(arm)
    tau = np.empty(2)
    dx = np.zeros(x.size)
    type(ctrl).kernel(cp, t, x, ref, tau, dx)
    return tau, dx


def test_K10_fat_shapes_and_index_map():
    ctrl = FATAdaptive(harmonics=1, omega_n=1.3)
    assert ctrl.n_states(ARM) + 4 == 34
    rng = np.random.default_rng(10)
    xc = rng.normal(size=30)
    w = ctrl.weights(ARM, xc)
    assert w["W_M"].shape == (6, 2) and w["W_C"].shape == (6, 2) and w["W_G"].shape == (3, 2)
    t = 0.8
    Z = ctrl.basis.matrix_basis(t, 2)
    z = ctrl.basis.z(t)
    est = ctrl.estimates(ARM, t, xc)
    np.testing.assert_allclose(est["M_hat"][0], w["W_M"].T @ Z, atol=1e-14)
    np.testing.assert_allclose(est["C_hat"][0], w["W_C"].T @ Z, atol=1e-14)
    np.testing.assert_allclose(est["G_hat"][0], w["W_G"].T @ z, atol=1e-14)
    for i in range(2):
        for j in range(2):
            assert abs(est["M_hat"][0, i, j] - w["W_M"][3 * j:3 * j + 3, i] @ z) < 1e-14
    # the kernel's control law u = M_hat a + C_hat v + G_hat - Kd r with these estimates
    q, qd = np.array([0.1, 1.4]), np.array([0.3, -0.2])
    ref = np.array([0.12, 1.45, 0.25, -0.1, 0.5, -2.0])
    lam, kd = 20.0, 0.05
    e, de = q - ref[:2], qd - ref[2:4]
    r, v, a = de + lam * e, ref[2:4] - lam * e, ref[4:6] - lam * de
    u = est["M_hat"][0] @ a + est["C_hat"][0] @ v + est["G_hat"][0] - kd * r
    tau, _ = fat_eval(ctrl, ARM, t, np.concatenate([q, qd, xc]), ref)
    np.testing.assert_allclose(tau, u, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("law", ["corrected", "paper_literal"])
def test_K11_update_law_is_the_scaled_gradient(law):
    rng = np.random.default_rng(11)
    qm, qc, qg = 2.0, 3.0, 5.0
    ctrl = FATAdaptive(q_m=qm, q_c=qc, q_g=qg, update_law=law)
    xc = rng.normal(size=30)
    q, qd = rng.normal(size=2), rng.normal(size=2)
    ref = rng.normal(size=6)
    t = 1.7
    _, dx = fat_eval(ctrl, ARM, t, np.concatenate([q, qd, xc]), ref)
    lam = 20.0
    e, de = q - ref[:2], qd - ref[2:4]
    r, v, a = de + lam * e, ref[2:4] - lam * e, ref[4:6] - lam * de
    Z = ctrl.basis.matrix_basis(t, 2)
    z = ctrl.basis.z(t)
    dW = ctrl.weights(ARM, dx[4:])
    if law == "corrected":
        np.testing.assert_allclose(dW["W_M"], -(Z @ np.outer(a, r)) / qm, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(dW["W_C"], -(Z @ np.outer(v, r)) / qc, rtol=1e-12, atol=1e-14)
        assert not np.allclose(dW["W_M"], -(Z @ np.outer(r, a)) / qm)
    else:
        np.testing.assert_allclose(dW["W_M"], -(Z @ np.outer(r, a)) / qm, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(dW["W_C"], -(Z @ np.outer(r, v)) / qc, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dW["W_G"], -np.outer(z, r) / qg, rtol=1e-12, atol=1e-14)
    # d/de r^T (W + e D)^T Z a = tr(D^T Z a r^T): the corrected law is minus the gradient of r^T M_hat a
    W, D = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    f = lambda s: r @ (W + s * D).T @ Z @ a  # noqa: E731
    assert abs((f(1e-6) - f(-1e-6)) / 2e-6 - np.trace(D.T @ Z @ np.outer(a, r))) < 1e-8


def toy_lyapunov(law):
    """K12: exactly representable plant M0 qdd + G0 = u (C = 0), basis z = [1]."""
    M0 = np.array([[2.0, 0.6], [0.6, 1.0]]) * 1e-3
    G0 = np.array([0.01, -0.02])
    ctrl = FATAdaptive(harmonics=0, kd=0.05, lam=20.0, q_m=1.0, q_c=1.0, q_g=1.0, update_law=law)
    cp = ctrl.parameters(FREE)
    kern = fatmod.fat_step
    rp = E1.parameters(FREE)
    from neuroarm.references.kernels import reference_eval

    ref = np.empty(6)
    tau = np.empty(2)
    Minv = np.linalg.inv(M0)

    def rhs(t, x):
        dx = np.zeros(x.size)
        reference_eval(rp, t, ref)
        kern(cp, t, x, ref, tau, dx)
        dx[:2] = x[2:4]
        dx[2:4] = Minv @ (tau - G0)
        return dx

    q0 = E1.evaluate(0.0, FREE)[0][0]
    x0 = np.concatenate([q0, [0.0, 0.0], np.zeros(10)])
    t = np.linspace(0, 10, 10_001)
    sol = solve_ivp(rhs, (0, 10), x0, method="DOP853", rtol=1e-10, atol=1e-13, t_eval=t)
    W_ideal = {"W_M": M0.T, "W_C": np.zeros((2, 2)), "W_G": G0[None, :]}
    qr = E1.evaluate(t, FREE)
    e, de = sol.y[:2].T - qr[0], sol.y[2:4].T - qr[1]
    r = de + 20.0 * e
    V = 0.5 * np.einsum("ti,ij,tj->t", r, M0, r)
    w = ctrl.weights(FREE, sol.y[4:].T)
    for name, Wi in W_ideal.items():
        V = V + 0.5 * np.sum((w[name] - Wi) ** 2, axis=(1, 2))
    return V


def test_K12_lyapunov_non_increasing_with_the_corrected_laws():
    V = toy_lyapunov("corrected")
    assert np.max(np.diff(V)) <= 1e-9
    assert abs(V[0] - 1.30e-3) < 0.01e-3 and abs(V[-1] - 6.2e-4) < 0.1e-4


@pytest.mark.slow
def test_K12_lyapunov_grows_with_the_paper_literal_laws():
    V = toy_lyapunov("paper_literal")
    assert V[-1] > 100 * V[0]


def test_K13_fat_restoring_sign():
    ctrl = painter_controller("fat", "s")
    ref = np.array([0.2, 1.5, 0.3, -0.4, 1.0, 2.0])
    delta = np.array([1e-3, -2e-3])
    x = np.concatenate([ref[:2] + delta, ref[2:4], np.zeros(30)])
    tau, _ = fat_eval(ctrl, ARM, 0.3, x, ref)
    np.testing.assert_allclose(tau, -0.05 * 20.0 * delta, rtol=1e-12)


def test_K14_set_S_and_T_reference_runs():
    s1 = simulate(ARM, painter_controller("fat", "s"), E1, **RK4)
    assert np.all(peak(s1) < 1.0)
    s2 = simulate(ARM, painter_controller("fat", "s"), E2, **RK4)
    assert peak(s2)[1] > 1.0  # the paper's claim: FAT needs more than the servo gives in E2
    for ref in (E1, E2):
        t = simulate(ARM, painter_controller("fat", "t"), ref, **RK4)
        assert t.ok and np.all(peak(t) < 1.0) and np.all(rms_after(t) < 5e-3)


def test_K14_set_P_start_spike_equals_gain_times_velocity_error():
    ctrl = painter_controller("fat", "p")
    q, qd, qdd = E2.evaluate(0.0, ARM)
    refv = np.concatenate([q[0], qd[0], qdd[0]])
    tau, _ = fat_eval(ctrl, ARM, 0.0, np.concatenate([q[0], [0.0, 0.0], np.zeros(30)]), refv)
    assert abs(abs(tau[1]) - 32.0) < 0.32


@pytest.mark.slow
def test_K14_set_P_reference_runs_lsoda():
    r = simulate(ARM, painter_controller("fat", "p"), E2, **LSODA)
    assert r.ok
    assert abs(peak(r)[1] - 32.0) < 0.32
    assert np.all(peak(r, 1.0) < 0.05)
    r1 = simulate(ARM, painter_controller("fat", "p"), E1, **LSODA)
    assert np.all(peak(r1, 1.0) < 0.05)


def test_K15_paper_literal_laws_diverge_in_E2():
    r = simulate(ARM, painter_controller("fat", "s", update_law="paper_literal"), E2, **RK4)
    e = rms_after(r) if r.ok else np.array([np.inf])
    assert np.max(e) > 0.1


# ---------------------------------------------------------------- NN (K16-K21)
def nn_eval(ctrl, arm, t, x, ref, cp=None):
    cp = ctrl.parameters(arm) if cp is None else cp
    tau = np.empty(2)
    dx = np.zeros(x.size)
    nnmod.lewis_nn_step(cp, t, x, ref, tau, dx)
    return tau, dx


def nn_reference(ctrl, x, ref):
    """Spec 7.2-7.5 in numpy: (u, dW, dV)."""
    net = ctrl.mlp
    W, V = net.unpack(x[4:])
    e, de = ref[:2] - x[:2], ref[2:4] - x[2:4]
    r = de + ctrl.lam * e
    xin = np.concatenate([e, de, ref[:2], ref[2:4], ref[4:6], [1.0]])
    zeta = V.T @ xin
    s, sp = net.sigma(zeta), np.diag(net.sigma_prime(zeta))
    b = ctrl.variant == "b"
    Zn = np.sqrt(np.sum(W ** 2) + np.sum(V ** 2))
    u = W.T @ s + ctrl.kv * r + (ctrl.kz * (Zn + ctrl.zb) * r if b else 0.0)
    dW = ctrl.f * np.outer(s, r)
    dV = ctrl.g * np.outer(xin, sp.T @ W @ r)
    if b:
        dW = dW - ctrl.f * np.outer(sp @ V.T @ xin, r) - ctrl.kappa * ctrl.f * np.linalg.norm(r) * W
        dV = dV - ctrl.kappa * ctrl.g * np.linalg.norm(r) * V
    return u, dW, dV


@pytest.mark.parametrize("variant", ["a", "b"])
@pytest.mark.parametrize("sig", ["lewis", "paper"])
def test_K16_nn_shapes_and_kernel_against_numpy(variant, sig):
    ctrl = LewisNN(variant=variant, sigmoid=sig, kv=0.3, lam=7.0, f=3.0, g=4.0, kappa=0.7, kz=0.2, zb=1.5)
    assert ctrl.n_states(ARM) + 4 == 134
    W, V = ctrl.mlp.unpack(ctrl.initial_state(ARM, None, None))
    assert W.shape == (10, 2) and V.shape == (11, 10) and not W.any()
    rng = np.random.default_rng(16)
    x = np.concatenate([rng.normal(size=4), rng.normal(scale=0.5, size=130)])
    ref = rng.normal(size=6)
    tau, dx = nn_eval(ctrl, ARM, 0.0, x, ref)
    u, dW, dV = nn_reference(ctrl, x, ref)
    gW, gV = ctrl.mlp.unpack(dx[4:])
    np.testing.assert_allclose(tau, u, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gW, dW, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(gV, dV, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("variant", ["a", "b"])
def test_K17_nn_restoring_sign(variant):
    ctrl = painter_controller(f"nn-{variant}", "s")
    ref = np.array([0.2, 1.5, 0.3, -0.4, 1.0, 2.0])
    delta = np.array([1e-3, -2e-3])
    V0 = ctrl.initial_V()
    x = np.concatenate([ref[:2] + delta, ref[2:4], np.zeros(20), V0.ravel()])
    tau, _ = nn_eval(ctrl, ARM, 0.0, x, ref)
    gain = 0.05 + (0.01 * (np.linalg.norm(V0) + 1.0) if variant == "b" else 0.0)
    np.testing.assert_allclose(tau, -gain * 20.0 * delta, rtol=1e-12)


def test_K18_e_modification_decay():
    f, g, kappa = 2.0, 3.0, 0.5
    ctrl = LewisNN(variant="b", f=f, g=g, kappa=kappa)
    cp = ctrl.parameters(ARM)
    cp[nnmod.C_BP] = 0.0   # keep only the -kappa |r| terms
    cp[nnmod.C_ROB] = 0.0
    rng = np.random.default_rng(18)
    ref = np.array([0.2, 1.5, 0.3, -0.4, 1.0, 2.0])
    x = np.concatenate([ref[:2] + [0.01, -0.02], ref[2:4] + [0.1, 0.05], rng.normal(size=130)])
    rn = np.linalg.norm(np.array([-0.1, -0.05]) + 20.0 * np.array([-0.01, 0.02]))
    T, h = 0.5, 1e-3
    w0, v0 = np.linalg.norm(x[4:24]), np.linalg.norm(x[24:])
    for k in range(int(T / h)):  # RK4 on the weights with q, qd (hence r) held fixed
        def d(y):
            return nn_eval(ctrl, ARM, 0.0, y, ref, cp)[1]
        k1 = d(x)
        k2 = d(x + 0.5 * h * k1)
        k3 = d(x + 0.5 * h * k2)
        k4 = d(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(np.linalg.norm(x[4:24]), w0 * np.exp(-kappa * f * rn * T), rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(x[24:]), v0 * np.exp(-kappa * g * rn * T), rtol=1e-9)


def test_K19_set_S_nn_b_reference_runs():
    for ref in (E1, E2):
        r = simulate(ARM, painter_controller("nn-b", "s"), ref, t_final=20.0, dt=2e-4, save_every=5)
        assert r.ok and np.all(peak(r) < 1.0)
        m = r.window(1.0, 10.0)
        assert np.all(np.sqrt(np.mean(r.error[m] ** 2, axis=0)) < 1e-3)
        d = r.diagnostics()
        assert d["norm_W"][-1] < 0.1 and d["norm_V"][-1] < 1.0 and np.max(d["norm_W"]) < 0.3


def test_K20_set_P_start_spike_nn_a():
    ctrl = painter_controller("nn-a", "p")
    q, qd, qdd = E2.evaluate(0.0, ARM)
    refv = np.concatenate([q[0], qd[0], qdd[0]])
    x = np.concatenate([q[0], [0.0, 0.0], ctrl.initial_state(ARM, None, None)])
    tau, _ = nn_eval(ctrl, ARM, 0.0, x, refv)
    assert abs(tau[1] - 80.0) < 0.8


@pytest.mark.slow
def test_K20_set_P_reference_run_lsoda():
    r = simulate(ARM, painter_controller("nn-a", "p"), E2, **LSODA)
    assert r.ok and abs(r.tau_cmd[0, 1] - 80.0) < 0.8 and np.all(peak(r, 1.0) < 0.05)


def test_K21_determinism_and_engines_agree():
    for kind in ("fat", "nn-b"):
        a = simulate(ARM, painter_controller(kind, "s"), E2, t_final=1.0, dt=2e-4)
        b = simulate(ARM, painter_controller(kind, "s"), E2, t_final=1.0, dt=2e-4)
        assert np.array_equal(a.q, b.q) and np.array_equal(a.xc, b.xc) and np.array_equal(a.tau_cmd, b.tau_cmd)
        p = simulate(ARM, painter_controller(kind, "s"), E2, t_final=0.01, dt=2e-4, engine="python")
        np.testing.assert_allclose(p.q, a.q[:p.q.shape[0]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.xc, a.xc[:p.xc.shape[0]], rtol=0, atol=1e-12)


def test_stiff_engines_agree():
    kw = dict(t_final=0.05, dt=1e-3, method="lsoda")
    c = simulate(ARM, painter_controller("fat", "t"), E1, **kw)
    p = simulate(ARM, painter_controller("fat", "t"), E1, engine="python", **kw)
    r = simulate(ARM, painter_controller("fat", "t"), E1, t_final=0.05, dt=2e-4, save_every=5)
    assert c.q.shape == r.q.shape and c.xc.shape == r.xc.shape
    np.testing.assert_allclose(c.q, p.q, atol=1e-12)
    np.testing.assert_allclose(c.q, r.q, atol=1e-7)
    with pytest.raises(ConfigError):
        simulate(ARM, painter_controller("fat", "t"), E1, control_period=1e-3, **kw)


# ---------------------------------------------------------------- saturation and sampled mode (K22-K23)
def test_K22_applied_torque_within_the_limit():
    r = simulate(ARM, painter_controller("fat", "s"), E2, t_final=2.0, dt=2e-4)
    assert np.max(np.abs(r.tau)) <= 1.0
    assert np.max(np.abs(r.tau_cmd)) > 1.0
    sat = np.mean(np.abs(r.tau_cmd) >= 1.0, axis=0)
    np.testing.assert_array_equal(np.abs(r.tau[np.abs(r.tau_cmd) >= 1.0]), 1.0)
    assert 0 < sat.max() < 1


@pytest.mark.parametrize("kind", ["fat", "nn-b"])
def test_K23_sampled_mode(kind):
    for ref in (E1, E2):
        r = simulate(ARM, painter_controller(kind, "t"), ref, t_final=10.0, dt=2e-4, control_period=1e-3, save_every=5)
        assert r.ok and np.all(rms_after(r) < 10e-3) and np.all(peak(r) < 1.0)
    p = simulate(ARM, painter_controller(kind, "p"), E2, t_final=10.0, dt=2e-4, control_period=1e-3, save_every=5)
    assert np.mean(np.any(np.abs(p.tau_cmd) >= 1.0, axis=1)) > 0.5


def test_painter_controller_names():
    assert painter_controller("nn-b", "t").kappa == 2.0
    assert painter_controller("FAT", "T").q_m == 100.0
    with pytest.raises(ConfigError):
        painter_controller("pid", "t")
    with pytest.raises(ConfigError):
        painter_controller("fat", "x")


# ---------------------------------------------------------------- the shipped scenarios
SCENARIOS = [i for i in scenario_ids() if i.startswith("painter-2dof/")]
STIFF = [i for i in SCENARIOS if load_scenario(i).config.sim.method != "rk4"]


@pytest.mark.parametrize("sid", [pytest.param(s, marks=pytest.mark.slow) if s in STIFF else s for s in SCENARIOS])
def test_scenario_within_expected_bands(sid):
    scenario = load_scenario(sid)
    _, metrics = run_scenario(scenario)
    assert scenario.config.expected, "every painter scenario carries bands"
    assert check_expected(metrics, scenario.config.expected) == []

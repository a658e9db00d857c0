"""Kim & Lewis (2000) regression: acceptance checks 7-21 of the specification.

Checks 1-6 (design and algebra) are in tests/test_hjb_design.py, check 9 also in
tests/test_cmac.py.  The default run keeps a fast subset of every kind; the remaining 20-s
scenario checks are marked slow.
"""

import numpy as np
import pytest
from scipy.integrate import simpson

from neuroarm import ParameterChange, SineTorque, TaskCircle, arm_from_preset, simulate
from neuroarm.approximators import CMAC
from neuroarm.controllers.hjb_design import hjb_design
from neuroarm.controllers.kim_lewis import (FAST_4X3, FAST_4X3_GAUSS, FAST_NONE, CMACController, OCTC,
                                           cmac_step, octc_step)
from neuroarm.kinematics.two_link import forward_kinematics
from neuroarm.metrics import mean_error, rms_error
from neuroarm.scenarios import check_expected, load_scenario, run_scenario, scenario_ids

ARM = arm_from_preset("lewis-2link")
ARM_F = arm_from_preset("lewis-2link", fv=0.2, fc=1.0)
DIST = [SineTorque(joint=1, amplitude=8.0, omega=2.0), SineTorque(joint=2, amplitude=8.0, omega=2.0, phase=np.pi / 2)]
SLOW, FAST = TaskCircle(omega=np.pi), TaskCircle(omega=4 * np.pi)
Q0 = (0.0, np.pi / 2)
IDS = [i for i in scenario_ids() if i.startswith("kim-lewis-2000/")]
_RUNS = {}


def run(name):
    if name not in _RUNS:
        _RUNS[name] = run_scenario(load_scenario(f"kim-lewis-2000/{name}"))
    return _RUNS[name]


def rms(name, window=(10.0, 20.0)):
    return rms_error(run(name)[0], window)


# ------------------------------------------------------------------ plant, trajectory (7, 8)
def test_plant_test_vectors():  # check 7
    q, qd = np.array([0.3, 1.2]), np.array([0.5, -0.7])
    np.testing.assert_allclose(ARM.mass_matrix(q), [[7.066846, 3.133423], [3.133423, 2.3]], atol=1e-6)
    np.testing.assert_allclose(ARM.coriolis_matrix(q, qd), [[1.500583, 0.428738], [1.071845, 0.0]], atol=1e-6)
    np.testing.assert_allclose(ARM.coriolis_matrix(q, qd) @ qd, [0.450175, 0.535922], atol=1e-6)
    np.testing.assert_allclose(ARM.gravity(q), [30.617539, 1.594417], atol=1e-6)
    g = ARM.gravity(q)
    np.testing.assert_allclose(g[0] - (0.8 + 2.3) * 9.8 * np.cos(0.3), 1.594417, atol=1e-6)
    eig = np.linalg.eigvalsh(ARM.mass_matrix((0.0, 0.0)))
    np.testing.assert_allclose(eig, [0.151459, 12.148541], atol=1e-6)
    eig4 = np.linalg.eigvalsh(arm_from_preset("lewis-2link", m2=4.0).mass_matrix((0.0, 0.0)))
    np.testing.assert_allclose(eig4, [0.155001, 20.644999], atol=1e-6)


def test_trajectory():  # check 8
    t = np.linspace(0, 2, 401)
    for ref, w in ((SLOW, np.pi), (FAST, 4 * np.pi)):
        qd_, dqd, ddqd = ref.evaluate(t, ARM)
        xy = np.array([forward_kinematics(ARM.l1, ARM.l2, q) for q in qd_]).reshape(len(t), 2)
        np.testing.assert_allclose(xy[:, 0], 1 + 0.05 * np.sin(w * t), atol=1e-12)
        np.testing.assert_allclose(xy[:, 1], 1 + 0.05 * np.cos(w * t), atol=1e-12)
        h = 1e-5
        qp, dqp, _ = ref.evaluate(t + h, ARM)
        qm, dqm, _ = ref.evaluate(t - h, ARM)
        np.testing.assert_allclose((qp - qm) / (2 * h), dqd, atol=1e-6)
        np.testing.assert_allclose((dqp - dqm) / (2 * h), ddqd, atol=1e-6 * max(1, w ** 2 / 10))
    q, dq, ddq = SLOW.evaluate(0.0, ARM)
    np.testing.assert_allclose(q[0], [0.0500216, 1.5195239], atol=1e-7)
    np.testing.assert_allclose(dq[0], [0.000197, -0.157286], atol=1e-6)
    np.testing.assert_allclose(ddq[0], [-0.469420, 0.492860], atol=1e-6)
    q, dq, ddq = FAST.evaluate(0.0, ARM)
    np.testing.assert_allclose(dq[0], [0.000787, -0.629145], atol=1e-6)
    np.testing.assert_allclose(ddq[0], [-7.510713, 7.885761], atol=1e-6)


# ------------------------------------------------------------------ pointwise Lyapunov identities (10, 11)
def _random_point(rng):
    q = rng.uniform(-np.pi, np.pi, 2)
    qd = rng.uniform(-3, 3, 2)
    ref = rng.uniform(-2, 2, 6)
    return q, qd, ref, rng.uniform(0, 20)


def _plant_accel(arm, q, qd, tau, tau_d):
    return arm.forward_dynamics(q, qd, tau - tau_d)


def _tau_d(t):
    return np.array([8 * np.sin(2 * t), 8 * np.cos(2 * t)])


@pytest.mark.parametrize("with_uncertainty", [False, True])
def test_octc_lyapunov_identity(with_uncertainty):  # check 10 (and Theorem 2 with F, tau_d in h)
    arm = ARM_F if with_uncertainty else ARM
    c = OCTC(model_friction=with_uncertainty, model_disturbance=with_uncertainty)
    d = c.design(arm)
    cp = c.parameters(arm)
    rng = np.random.default_rng(10)
    for _ in range(200):
        q, qd, ref, t = _random_point(rng)
        tau = np.empty(2)
        octc_step.py_func(cp, t, np.concatenate([q, qd]), ref, tau, np.empty(4))
        qdd = _plant_accel(arm, q, qd, tau, _tau_d(t) if with_uncertainty else np.zeros(2))
        e, de, dde = ref[:2] - q, ref[2:4] - qd, ref[4:] - qdd
        r = de + d.Lam @ e
        dr = dde + d.Lam @ de
        M = arm.mass_matrix(q)
        Vdot = e @ d.K @ de + r @ M @ dr + 0.5 * r @ arm.mass_matrix_dot(q, qd) @ r
        z = np.concatenate([e, r])
        rhs = -0.5 * z @ d.Q @ z - 0.5 * r @ d.Rinv @ r
        assert Vdot == pytest.approx(rhs, rel=1e-10, abs=1e-10 * (1 + abs(rhs)))


def test_cmac_lyapunov_identity():  # check 11
    c = CMACController(kz=8.0, delta=0.0)
    d = c.design(ARM_F)
    cp = c.parameters(ARM_F)
    cmac = CMAC()
    rng = np.random.default_rng(11)
    for _ in range(100):
        q, qd, ref, t = _random_point(rng)
        What = rng.normal(0, 5, (81, 2))
        W = rng.normal(0, 5, (81, 2))
        x = np.concatenate([q, qd, What.ravel()])
        tau = np.empty(2)
        dx = np.zeros_like(x)
        cmac_step.py_func(cp, t, x, ref, tau, dx)
        dWhat = dx[4:].reshape(81, 2)
        taud = _tau_d(t)
        qdd = _plant_accel(ARM_F, q, qd, tau, taud)
        e, de, dde = ref[:2] - q, ref[2:4] - qd, ref[4:] - qdd
        r = de + d.Lam @ e
        dr = dde + d.Lam @ de
        M = ARM_F.mass_matrix(q)
        Vm = ARM_F.coriolis_matrix(q, qd)
        h0 = M @ (ref[4:] + d.Lam @ de) + Vm @ (ref[2:4] + d.Lam @ e) + ARM_F.friction(qd) + ARM_F.gravity(q)
        phi = cmac.features(q.tolist() + qd.tolist())
        eps = h0 - W.T @ phi
        Wt = W - What
        Ldot = (e @ d.K @ de + r @ M @ dr + 0.5 * r @ ARM_F.mass_matrix_dot(q, qd) @ r
                - np.sum(Wt * dWhat) / c.gamma)
        z = np.concatenate([e, r])
        rhs = (-0.5 * z @ d.Q @ z - 0.5 * r @ d.Rinv @ r + r @ (eps + taud) - 8.0 * np.linalg.norm(r)
               + c.kappa * np.linalg.norm(z) * np.sum(Wt * What))
        assert Ldot == pytest.approx(rhs, rel=1e-10, abs=1e-9 * (1 + abs(rhs)))


# ------------------------------------------------------------------ trajectory-level properties (12, 13)
@pytest.mark.parametrize("ref,q0", [(SLOW, Q0), (FAST, Q0), (SLOW, (0.0, 0.0)), (SLOW, (1.0, -1.0))])
def test_octc_exact_v_decreasing_and_bounded(ref, q0):  # check 12
    res = simulate(ARM, OCTC(), ref, t_final=20.0, dt=1e-3, q0=q0)
    diag = res.diagnostics()
    V = diag["lyapunov_V"]
    assert res.ok and V[0] > 0
    assert np.max(np.diff(V)) <= 1e-12
    # The bound is checked above the integrator's floor: on the fast circle at 1 ms, V stalls
    # near 1e-18 V(0) after 18 s (RK4 truncation error, e ~ 1e-9 rad) while the bound keeps
    # falling; at dt = 0.5 ms the bound holds everywhere (see the reproduction report).
    above_floor = V > 1e-15 * V[0]
    assert np.all(V[above_floor] <= diag["lyapunov_V_bound"][above_floor] * (1 + 1e-9))


def _realised_cost(alpha, extra):
    d = hjb_design(30.0, -3.0, 30.0)
    dist = [SineTorque(joint=1, amplitude=0.5, omega=3.0)] if extra else []
    res = simulate(ARM, OCTC(Q22=30.0 * alpha), SLOW, t_final=5.0, dt=1e-3, q0=Q0, disturbance=dist)
    e, de = res.error, res.error_rate
    r = de + e @ d.Lam.T
    # tau = h + alpha R^-1 r - tau_d, i.e. u = -alpha R^-1 r + tau_d(t)
    u = -alpha * r @ d.Rinv.T + res.tau_d
    z = np.hstack([e, r])
    L = 0.5 * np.einsum("ti,ij,tj->t", z, d.Q, z) + 0.5 * np.einsum("ti,ij,tj->t", u, d.R, u)
    V = OCTC().diagnostics(res)["lyapunov_V"]
    s = u + r @ d.Rinv.T
    gap = 0.5 * np.einsum("ti,ij,tj->t", s, d.R, s)
    C = simpson(L, x=res.t) + V[-1] - V[0]
    return C / V[0], simpson(gap, x=res.t) / V[0]


@pytest.mark.parametrize("alpha,extra,expected", [(1.0, False, 0.0), (0.5, False, 0.236), (2.0, False, 0.236),
                                                  (0.8, False, 0.024), (1.25, False, 0.024), (1.0, True, 0.079)])
def test_optimality_identity(alpha, extra, expected):  # check 13
    C, gap = _realised_cost(alpha, extra)
    assert C == pytest.approx(gap, abs=1e-6)
    if expected == 0.0:
        assert C < 1e-6
    else:
        assert C == pytest.approx(expected, abs=0.0015)


# ------------------------------------------------------------------ engine agreement, determinism (21)
@pytest.mark.parametrize("controller,plant,dist", [(OCTC(drop_gravity_term=True), ARM, []),
                                                   (OCTC(model_friction=True, model_disturbance=True), ARM_F, DIST),
                                                   (CMACController(), ARM_F, DIST),
                                                   (CMACController(cmac=CMAC(normalize=True, shape="triangular")),
                                                    ARM_F, DIST)])
def test_compiled_matches_python_engine(controller, plant, dist):
    kw = dict(t_final=0.04, dt=1e-3, q0=Q0, disturbance=dist, log_states="all")
    a = simulate(plant, controller, FAST, **kw)
    b = simulate(plant, controller, FAST, engine="python", **kw)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.xc, b.xc, rtol=1e-12, atol=1e-12)
    for name, series in a.state_norms.items():
        np.testing.assert_allclose(series, b.state_norms[name], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=1e-12, atol=1e-10)


def test_general_cmac_path_matches_fast_path():
    """The paper's 4x3 CMAC through the scalar fast path and through the general in-place
    Kronecker path (forced by a 3x3x3x3 CMAC with one duplicate-free but reordered field list)."""
    fast = CMACController()
    general_cp = fast.parameters(ARM_F).copy()
    general_cp[15] = 0.0  # _C_FAST off
    x = np.concatenate([[0.1, 1.4, 0.3, -0.2], np.random.default_rng(5).normal(0, 3, 162)])
    ref = np.array([0.05, 1.5, 0.0, -0.6, -7.5, 7.9])
    out = []
    for cp in (fast.parameters(ARM_F), general_cp):
        tau, dx = np.empty(2), np.zeros(166)
        cmac_step(cp, 0.3, x, ref, tau, dx)
        out.append((tau, dx[4:]))
    np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-13)
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("cmac,path", [
    (CMAC(), FAST_4X3_GAUSS),
    (CMAC(centers=[(0.5, 1.25, 2.0), (-3.0, -1.0, 1.0), (-0.2, 0.0, 0.2), (1.0, 2.0, 3.0)],
          widths=[(0.7,) * 3, (2.0,) * 3, (0.15,) * 3, (1.0,) * 3]), FAST_4X3_GAUSS),
    (CMAC(centers=[(-1.0, 0.0, 1.0), (-1.0, 0.1, 1.0), (-1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)]), FAST_4X3),
    (CMAC(widths=[(1.0, 0.9, 1.0)] + [(1.0,) * 3] * 3), FAST_4X3),
    (CMAC(shape="triangular", widths=1.5), FAST_4X3),
    (CMAC(normalize=True), FAST_NONE)])
def test_cmac_law_against_numpy(cmac, path):
    """tau (40), (44) and dW/dt (45) of the compiled law on each of its paths against numpy's
    features, including inputs so far out that the shared exponentials give way to one per field."""
    ctl = CMACController(cmac=cmac, kz=8.0)
    assert ctl._fast_path() == path
    cp = ctl.parameters(ARM_F)
    d = ctl.design(ARM_F)
    rng = np.random.default_rng(11)
    ref = np.array([0.05, 1.5, 0.0, -0.6, -7.5, 7.9])
    for far in (None, 0, 2, 3):
        x = np.concatenate([rng.uniform(-1.5, 2.5, 4), rng.normal(0, 3, 162)])
        if far is not None:
            x[far] = 40.0 if far != 3 else -400.0
        W = x[4:].reshape(81, 2)
        phi = cmac.features(x[:4])
        e, de = ref[:2] - x[:2], ref[2:4] - x[2:4]
        r = de + d.Lam @ e
        nz = np.sqrt(e @ e + r @ r)
        tau_np = W.T @ phi + d.Rinv @ r + 8.0 * r / (np.linalg.norm(r) + ctl.delta)
        dW_np = ctl.gamma * (np.outer(phi, r) - ctl.kappa * nz * W)
        tau, dx = np.empty(2), np.zeros(166)
        cmac_step(cp, 0.3, x, ref, tau, dx)
        np.testing.assert_allclose(tau, tau_np, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(dx[4:], dW_np.ravel(), rtol=1e-13, atol=1e-12 * np.abs(dW_np).max())


def test_determinism_and_step_size_fig6b():  # check 21 (fast subset)
    a = run("fig6b")[0]
    b = run_scenario(load_scenario("kim-lewis-2000/fig6b"))[0]
    assert np.array_equal(a.q, b.q) and np.array_equal(a.xc, b.xc) and np.array_equal(a.tau, b.tau)
    assert a.state_norms.keys() == b.state_norms.keys() == {"W"}
    assert np.array_equal(a.state_norms["W"], b.state_norms["W"])
    half = run_scenario(load_scenario("kim-lewis-2000/fig6b", ["sim.dt=0.0005"]))[0]
    np.testing.assert_allclose(rms_error(half, (10, 20)), rms_error(a, (10, 20)), rtol=0.02)


# ------------------------------------------------------------------ scenario outcomes (14-20)
FAST_SCENARIOS = ["fig3a", "fig4a", "fig6b"]


@pytest.mark.parametrize("name", [pytest.param(i.split("/")[-1], marks=() if i.split("/")[-1] in FAST_SCENARIOS
                                               else pytest.mark.slow) for i in IDS])
def test_scenario_within_expected_bands(name):  # checks 14, 15, 16, 19 (bands in the files)
    scenario = load_scenario(f"kim-lewis-2000/{name}")
    _, metrics = run(name)
    assert check_expected(metrics, scenario.config.expected) == []


def test_fig4a_gravity_error_persists():  # check 15
    res = run("fig4a")[0]
    assert 0.18 <= mean_error(res, (10, 20))[0] <= 0.22
    assert rms_error(res, (10, 20))[1] < 0.01
    assert rms_error(res, (15, 20))[0] > 0.15


def test_fig6b_mass_change():  # check 19 (fast subset)
    res, m = run("fig6b")
    assert max(m["max_error_rad"]) < 0.05
    assert res.diagnostics()["norm_W"].max() < 1e3
    octc = simulate(ARM_F, OCTC(), FAST, t_final=20.0, dt=1e-3, q0=Q0, disturbance=DIST,
                    changes=[ParameterChange(t=5.0, param="m2", value=4.0),
                             ParameterChange(t=12.0, param="m2", value=2.3)])
    assert np.all(rms_error(res, (10, 20)) < rms_error(octc, (10, 20)))


@pytest.mark.slow
@pytest.mark.parametrize("suffix", ["", "-kz0"])
def test_fig5_cmac_learns(suffix):  # check 17
    for name, base, factor in ((f"fig5a{suffix}", "pd-slow", 0.2), (f"fig5b{suffix}", "pd-fast", 0.6)):
        assert np.all(rms(name) < factor * rms(name, (0.0, 2.0)))
        assert np.all(rms(name) < 0.1 * rms(base))


@pytest.mark.slow
@pytest.mark.parametrize("suffix", ["", "-kz0"])
def test_fig6_cmac_beats_octc(suffix):  # checks 18, 19
    assert np.all(rms(f"fig6a{suffix}") < 0.5 * rms("octc-fast-fricdist"))
    assert np.all(rms(f"fig6b{suffix}") < rms("octc-fast-fricdist-mass"))
    res, m = run(f"fig6b{suffix}")
    assert max(m["max_error_rad"]) < 0.05 and res.diagnostics()["norm_W"].max() < 1e3


@pytest.mark.slow
@pytest.mark.parametrize("cmac,octc,pd", [("fig5a", "fig4a", "pd-slow"), ("cmac-slow-fricdist", "fig4b", "pd-slow-fricdist"),
                                          ("fig6a", "octc-fast-fricdist", "pd-fast-fricdist"),
                                          ("fig6b", "octc-fast-fricdist-mass", "pd-fast-fricdist-mass")])
def test_ordering_in_uncertain_cases(cmac, octc, pd):  # check 20
    assert np.all(rms(cmac) < rms(octc)) and np.all(rms(octc) < rms(pd))


@pytest.mark.slow
@pytest.mark.parametrize("name", [i.split("/")[-1] for i in IDS])
def test_step_size_insensitivity(name):  # check 21
    a = rms(name)
    b = rms_error(run_scenario(load_scenario(f"kim-lewis-2000/{name}", ["sim.dt=0.0005"]))[0], (10, 20))
    if np.all(a < 1e-6):  # Fig. 3: errors at round-off level, no relative comparison is meaningful
        assert np.all(b < 1e-6)
    else:
        np.testing.assert_allclose(b, a, rtol=0.02)


@pytest.mark.slow
def test_kz0_weights_bounded_over_100s():  # spec 8.4: no drift with kz = 0
    res = simulate(ARM_F, CMACController(kz=0.0), FAST, t_final=100.0, dt=1e-3, q0=Q0, disturbance=DIST, save_every=10)
    w = res.diagnostics()["norm_W"]
    late = res.window(20, 100)
    assert w[late].max() < 400 and w[late].min() > 100
    for t0 in range(20, 100, 10):
        assert rms_error(res, (t0, t0 + 10))[0] < 0.01

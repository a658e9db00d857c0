"""The papers' controllers for n joints (octc_n, cmac_n, lewis_nn_n, fat_n).

At n = 2 on the lewis-2link URDF each law equals the two-link law where the maths is the
same; on 3-, 6- and 7-joint arms each law equals an independent numpy evaluation of its
equations; the Lyapunov-type properties the papers prove are checked pointwise; closed loops
on planar3 (and, marked slow, the UR5) track a joint sinusoid, compiled equal to uncompiled.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from conftest import assert_identical
from numpy.testing import assert_allclose

pytest.importorskip("yourdfpy")

from neuroarm.approximators.cmac import CMAC  # noqa: E402
from neuroarm.controllers.fat import FATAdaptive  # noqa: E402
from neuroarm.controllers.fat_nd import FATSerial  # noqa: E402
from neuroarm.controllers.kim_lewis import OCTC, CMACController  # noqa: E402
from neuroarm.controllers.kim_lewis_nd import MAX_STATES, CMACSerial, OCTCSerial  # noqa: E402
from neuroarm.controllers.lewis_nn import LewisNN  # noqa: E402
from neuroarm.controllers.lewis_nn_nd import LewisNNSerial  # noqa: E402
from neuroarm.errors import ConfigError  # noqa: E402
from neuroarm.plants import arm_from_preset  # noqa: E402
from neuroarm.plants.serial import arm_from_urdf  # noqa: E402

D2 = dict(Q11=[[120.0, 20.0], [20.0, 80.0]], Q12=[[-10.0, -2.0], [-2.0, -8.0]], Q22=[30.0, 40.0])


@pytest.fixture(scope="module")
def two():
    """The lewis-2link preset and its URDF (equal dynamics), with the same friction."""
    return (arm_from_preset("lewis-2link", fv=0.2, fc=1.0),
            arm_from_urdf("lewis-2link", fv=0.2, fc=1.0))


def _call(controller, arm, x, ref, t=0.3, compiled=False):
    k = type(controller).kernel
    tau, dx = np.zeros(arm.n_dof), np.zeros(x.size)
    (k if compiled else k.py_func)(controller.parameters(arm), t, x, ref, tau, dx)
    return tau, dx[2 * arm.n_dof:]


def _states(rng, controller, arm, count=4, scale=1.0):
    n = arm.n_dof
    for _ in range(count):
        x = np.concatenate([rng.uniform(-1, 1, 2 * n), scale * rng.normal(size=controller.n_states(arm))])
        yield x, rng.uniform(-1, 1, 3 * n)


def _same_law(a, b, pre, urdf, rng, exact=False):
    """Torque and state derivative of the two-link law ``a`` and the n-joint law ``b`` at n = 2."""
    for x, ref in _states(rng, a, pre):
        ta, da = _call(a, pre, x, ref)
        tb, db = _call(b, urdf, x, ref)
        if exact:
            assert np.array_equal(ta, tb) and np.array_equal(da, db)
        scale = max(1.0, np.abs(ta).max())
        assert_allclose(tb, ta, rtol=1e-12, atol=1e-12 * scale)
        assert_allclose(db, da, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(da).max() if da.size else 0.0))


# ------------------------------------------------------------------ n = 2: the two-link laws
@pytest.mark.parametrize("design", ({}, D2))
def test_octc_n_is_the_two_link_octc(two, rng, design):
    pre, urdf = two
    _same_law(OCTC(**design), OCTCSerial(**design).bind(urdf), pre, urdf, rng)
    # the model may differ from the plant: m2 = 4.0 kg is a 1.7 kg point load at the tip
    heavy = OCTC(**design, model=arm_from_preset("lewis-2link", m2=4.0, fv=0.2, fc=1.0), model_friction=True)
    heavy_n = OCTCSerial(**design, model=arm_from_urdf("lewis-2link", fv=0.2, fc=1.0, payload=dict(mass=1.7)),
                         model_friction=True)
    _same_law(heavy, heavy_n, pre, urdf, rng)
    dist = dict(model_disturbance=True, disturbance_amplitude=[8.0, 8.0], disturbance_omega=[2.0, 2.0],
                disturbance_phase=[0.0, np.pi / 2])
    _same_law(OCTC(**design, **dist), OCTCSerial(**design, **dist).bind(urdf), pre, urdf, rng)


@pytest.mark.parametrize("cmac", (None, dict(centers=[[-1, 0, 1]] * 4, normalize=True),
                                  dict(centers=[[-1, 0, 1], [-1, 1], [-0.5, 0.5, 1.5], [0, 1]], shape="triangular",
                                       widths=0.8)))
def test_cmac_n_full_grid_is_the_two_link_cmac(two, rng, cmac):
    pre, urdf = two
    kw = {} if cmac is None else {"cmac": cmac}
    a, b = CMACController(**kw, **D2), CMACSerial(grouping="full", **kw, **D2)
    assert a.n_states(pre) == b.n_states(urdf)
    _same_law(a, b, pre, urdf, rng)


@pytest.mark.parametrize("options", (dict(variant="a"), dict(variant="b", lam=[3.0, 4.0], kv=[2.0, 5.0], kz=0.3),
                                     dict(variant="b", sigmoid="paper", n_hidden=4)))
def test_lewis_nn_n_is_the_two_link_network(two, rng, options):
    pre, urdf = two
    a, b = LewisNN(**options), LewisNNSerial(**options)
    assert np.array_equal(a.initial_state(pre, None, None), b.initial_state(urdf, None, None))
    _same_law(a, b, pre, urdf, rng, exact=True)  # the same arithmetic in the same order


@pytest.mark.parametrize("options", (dict(), dict(update_law="paper_literal", lam=[3.0, 4.0], kd=[2.0, 5.0],
                                                  harmonics=2, sigma_mod=0.1)))
def test_fat_n_is_the_two_link_fat(two, rng, options):
    pre, urdf = two
    _same_law(FATAdaptive(**options), FATSerial(**options), pre, urdf, rng)


def test_saturation_freeze_matches(rng):
    """The freeze-on-saturation flag reads the arm's torque limits per joint."""
    pre = arm_from_preset("painter-2dof")
    urdf = arm_from_urdf("lewis-2link", tau_max=pre.torque_limit())
    _same_law(LewisNN(adapt_freeze_on_sat=True), LewisNNSerial(adapt_freeze_on_sat=True), pre, urdf, rng, exact=True)
    _same_law(FATAdaptive(adapt_freeze_on_sat=True), FATSerial(adapt_freeze_on_sat=True), pre, urdf, rng)


# ------------------------------------------------------------------ n joints: the equations
@pytest.mark.parametrize("name", ("planar3", "ur5"))
def test_octc_n_robot_function(name, rng):
    """``tau = M a + V_m(q, qd) (qd_d + Lam e) + g + F + R^-1 r`` with M and the Christoffel
    V_m of the numpy reference of the arm (the compiled law takes V_m r by polarisation)."""
    arm = arm_from_urdf(name, fv=0.3, fc=0.2, fc_smoothing=0.05, rotor_inertia=0.02, payload=dict(mass=1.5))
    n = arm.n_dof
    Q11 = np.diag(np.linspace(40.0, 90.0, n)) + 2.0
    ctl = OCTCSerial(Q11=Q11.tolist(), Q12=-4.0, Q22=np.linspace(20, 40, n).tolist(), model_friction=True).bind(arm)
    d = ctl.design(arm)
    for x, ref in _states(rng, ctl, arm, count=6):
        q, qd = x[:n], x[n:]
        e, de = ref[:n] - q, ref[n:2 * n] - qd
        r = de + d.Lam @ e
        a = ref[2 * n:] + d.Lam @ de
        expected = (arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ (ref[n:2 * n] + d.Lam @ e)
                    + arm.gravity(q) + arm.friction(qd) + d.Rinv @ r)
        tau, _ = _call(ctl, arm, x, ref)
        assert_allclose(tau, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
        tau_c, _ = _call(ctl, arm, x, ref, compiled=True)
        assert np.array_equal(tau, tau_c)


@pytest.mark.parametrize("name", ("planar3", "ur5"))
def test_octc_n_lyapunov_derivative(name, rng):
    """Theorem 2 (37) at random states of the exact-model loop: ``dV/dt = -1/2 z^T Q z -
    1/2 r^T R^-1 r`` for ``V = 1/2 e^T K e + 1/2 r^T M r``, by the chain rule from the plant
    (it holds only if ``dM/dt - 2 V_m`` is skew: a wrong Coriolis factorisation fails it)."""
    arm = arm_from_urdf(name, payload=dict(mass=0.8))
    n = arm.n_dof
    ctl = OCTCSerial(Q11=60.0, Q12=-5.0, Q22=25.0).bind(arm)
    d = ctl.design(arm)
    for x, ref in _states(rng, ctl, arm, count=6):
        q, qd = x[:n], x[n:]
        tau, _ = _call(ctl, arm, x, ref)
        qdd = arm.forward_dynamics(q, qd, tau)
        e, de, dde = ref[:n] - q, ref[n:2 * n] - qd, ref[2 * n:] - qdd
        r, dr = de + d.Lam @ e, dde + d.Lam @ de
        M = arm.mass_matrix(q)
        dV = e @ d.K @ de + r @ M @ dr + 0.5 * r @ arm.mass_matrix_dot(q, qd) @ r
        z = np.concatenate([e, r])
        expected = -0.5 * z @ d.Q @ z - 0.5 * r @ d.Rinv @ r
        assert dV == pytest.approx(expected, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", ("planar3", "ur5"))
def test_cmac_n_per_joint_law(name, rng):
    """Per-joint CMACs: ``phi`` the joints' own Kronecker features stacked, ``tau = W^T phi +
    R^-1 r + k_z r / (||r|| + delta)``, ``dW = gamma (phi r^T - kappa ||z|| W)``."""
    arm = arm_from_urdf(name)
    n = arm.n_dof
    ctl = CMACSerial(Q11=50.0, Q12=-4.0, Q22=20.0, gamma=300.0, kappa=0.01, kz=3.0, delta=0.05,
                     cmac=dict(centers=[[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0]], widths=[[1.0] * 3, [2.0] * 3]))
    d = ctl.design(arm)
    assert ctl.n_states(arm) == 9 * n * n
    for x, ref in _states(rng, ctl, arm, count=4):
        q, qd = x[:n], x[n:2 * n]
        W = x[2 * n:].reshape(9 * n, n)
        c = CMAC(centers=[[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0]], widths=[[1.0] * 3, [2.0] * 3])
        phi = np.concatenate([c.features([q[i], qd[i]]) for i in range(n)])
        assert_allclose(ctl.features(arm, x, ref), phi, rtol=1e-15)
        e, de = ref[:n] - q, ref[n:2 * n] - qd
        r = de + d.Lam @ e
        nz = np.sqrt(e @ e + r @ r)
        tau, dW = _call(ctl, arm, x, ref)
        assert_allclose(tau, W.T @ phi + d.Rinv @ r + 3.0 * r / (np.linalg.norm(r) + 0.05), rtol=1e-12, atol=1e-12)
        assert_allclose(dW.reshape(W.shape), 300.0 * (np.outer(phi, r) - 0.01 * nz * W), rtol=1e-12, atol=1e-10)
        tau_c, dW_c = _call(ctl, arm, x, ref, compiled=True)
        assert np.array_equal(tau, tau_c) and np.array_equal(dW, dW_c)


def test_cmac_n_robust_term_and_bounded_weights(rng):
    """(44): the robust term adds ``k_z r / (||r|| + delta)``, of norm below ``k_z``; (45): the
    weight norm decreases outside the ball ``||W||_F <= ||phi|| ||r|| / (kappa ||z||)`` (the
    e-modification bound of Theorem 3's UUB argument)."""
    arm = arm_from_urdf("ur5")
    on, off = CMACSerial(kz=8.0, delta=0.01), CMACSerial(kz=0.0)
    for x, ref in _states(rng, on, arm, count=5):
        t_on, dW = _call(on, arm, x, ref)
        t_off, _ = _call(off, arm, x, ref)
        n = 6
        e, de = ref[:n] - x[:n], ref[n:2 * n] - x[n:2 * n]
        r = de + on.design(arm).Lam @ e
        v = t_on - t_off
        assert_allclose(v, 8.0 * r / (np.linalg.norm(r) + 0.01), rtol=1e-10)
        assert np.linalg.norm(v) < 8.0
        phi = on.features(arm, x, ref)
        nz = np.sqrt(e @ e + r @ r)
        radius = np.linalg.norm(phi) * np.linalg.norm(r) / (on.kappa * nz)
        W = x[2 * n:].reshape(-1, n)
        big = W * (2.0 * radius / np.linalg.norm(W))
        xb = np.concatenate([x[:2 * n], big.ravel()])
        _, dWb = _call(on, arm, xb, ref)
        assert np.sum(big * dWb.reshape(big.shape)) < 0.0


@pytest.mark.parametrize("name", ("planar3", "panda"))
def test_lewis_nn_n_network_and_tuning(name, rng):
    """The network of 5 n + 1 inputs against the numpy MLP, and variant (b)'s tuning:
    ``<W, dW>/f + <V, dV>/g = r^T W^T sigma - kappa ||r|| ||Z||_F^2`` (the sigma' terms cancel),
    negative once ``||Z||_F > sqrt(N_h) / kappa`` (Lewis, Yesildirek & Liu 1996, Theorem 3.1)."""
    arm = arm_from_urdf(name)
    n = arm.n_dof
    ctl = LewisNNSerial(variant="b", n_hidden=6, lam=[2.0 + i for i in range(n)], kv=3.0, f=4.0, g=2.0, kappa=0.5,
                        kz=0.2, zb=1.5)
    net = ctl.network(n)
    assert net.n_in == 5 * n + 1 and ctl.n_states(arm) == 6 * n + (5 * n + 1) * 6
    lam = np.array([2.0 + i for i in range(n)])
    for x, ref in _states(rng, ctl, arm, count=4, scale=0.5):
        W, V = net.unpack(x[2 * n:])
        e, de = ref[:n] - x[:n], ref[n:2 * n] - x[n:2 * n]
        xin = np.concatenate([e, de, ref, [1.0]])
        r = de + lam * e
        s = net.hidden(V, xin)
        Z = np.sqrt(np.sum(W ** 2) + np.sum(V ** 2))
        tau, dZ = _call(ctl, arm, x, ref)
        assert_allclose(tau, W.T @ s + (3.0 + 0.2 * (Z + 1.5)) * r, rtol=1e-12, atol=1e-12)
        dW, dV = net.unpack(dZ)
        sp = net.sigma_prime(V.T @ xin)
        assert_allclose(dW, 4.0 * (np.outer(s - sp * (V.T @ xin), r) - 0.5 * np.linalg.norm(r) * W), atol=1e-12)
        power = np.sum(W * dW) / 4.0 + np.sum(V * dV) / 2.0
        assert power == pytest.approx(r @ W.T @ s - 0.5 * np.linalg.norm(r) * Z ** 2, rel=1e-10, abs=1e-12)
        big = np.concatenate([x[:2 * n], x[2 * n:] * (2.0 * np.sqrt(6) / 0.5 / Z)])
        Wb, Vb = net.unpack(big[2 * n:])
        _, dZb = _call(ctl, arm, big, ref)
        dWb, dVb = net.unpack(dZb)
        assert np.sum(Wb * dWb) / 4.0 + np.sum(Vb * dVb) / 2.0 < 0.0
        tau_c, dZ_c = _call(ctl, arm, x, ref, compiled=True)
        assert np.array_equal(tau, tau_c) and np.array_equal(dZ, dZ_c)


@pytest.mark.parametrize("name", ("planar3", "ur5"))
def test_fat_n_regressors(name, rng):
    """``u = M_hat a + C_hat v + G_hat - Kd r`` with the estimates of the weights (numpy,
    ``Z = I_n (x) z``) and ``dW_M = -Q_M^-1 (Z_M a r^T + sigma W_M)`` (and likewise C, G)."""
    arm = arm_from_urdf(name)
    n = arm.n_dof
    ctl = FATSerial(lam=4.0, kd=[1.0 + i for i in range(n)], q_m=2.0, q_c=4.0, q_g=0.5, harmonics=2, omega_n=1.3,
                    sigma_mod=0.05)
    t = 0.7
    Z = ctl.basis.matrix_basis(t, n)
    z = ctl.basis.z(t)
    for x, ref in _states(rng, ctl, arm, count=4):
        est = ctl.estimates(arm, t, x[2 * n:])
        e, de = x[:n] - ref[:n], x[n:2 * n] - ref[n:2 * n]
        r, v, a = de + 4.0 * e, ref[n:2 * n] - 4.0 * e, ref[2 * n:] - 4.0 * de
        kd = 1.0 + np.arange(n)
        tau, dx = _call(ctl, arm, x, ref, t=t)
        assert_allclose(tau, est["M_hat"][0] @ a + est["C_hat"][0] @ v + est["G_hat"][0] - kd * r, rtol=1e-12,
                        atol=1e-12)
        w, dw = ctl.weights(arm, x[2 * n:]), ctl.weights(arm, dx)
        assert_allclose(dw["W_M"], -0.5 * (Z @ np.outer(a, r) + 0.05 * w["W_M"]), atol=1e-13)
        assert_allclose(dw["W_C"], -0.25 * (Z @ np.outer(v, r) + 0.05 * w["W_C"]), atol=1e-13)
        assert_allclose(dw["W_G"], -2.0 * (np.outer(z, r) + 0.05 * w["W_G"]), atol=1e-13)
        tau_c, dx_c = _call(ctl, arm, x, ref, t=t, compiled=True)
        assert np.array_equal(tau, tau_c) and np.array_equal(dx, dx_c)


# ------------------------------------------------------------------ configuration
def test_bad_input():
    ur5, panda = arm_from_urdf("ur5"), arm_from_urdf("panda")
    with pytest.raises(ConfigError, match="must have the plant's kinematics"):
        OCTCSerial(model=panda).parameters(ur5)
    with pytest.raises(ConfigError, match="needs a serial arm"):
        OCTCSerial(model=ur5).parameters(arm_from_preset("lewis-2link"))
    with pytest.raises(ConfigError, match="has no model of the arm"):
        OCTCSerial().parameters(ur5)
    with pytest.raises(ConfigError, match="grows as"):
        CMACSerial(grouping="full").n_states(ur5)
    assert 3 ** 12 * 6 > MAX_STATES
    with pytest.raises(ConfigError, match="one CMAC per joint"):
        CMACSerial(cmac=[CMAC(centers=[[0.0, 1.0]] * 2)] * 2).parameters(ur5)
    with pytest.raises(ConfigError, match="has 4 inputs"):
        CMACSerial(cmac=CMAC()).parameters(ur5)
    with pytest.raises(ConfigError, match="lam and controller.kv must be > 0"):
        LewisNNSerial(kv=[1.0, 0.0, 1.0]).parameters(arm_from_urdf("planar3"))
    with pytest.raises(ConfigError, match="one value per joint"):
        FATSerial(kd=[1.0, 2.0]).parameters(arm_from_urdf("planar3"))


def test_octc_n_pickles_and_rebinds():
    arm = arm_from_urdf("planar3")
    ctl = OCTCSerial(Q22=12.0).bind(arm)
    again = pickle.loads(pickle.dumps(ctl))
    assert again == ctl and type(again).kernel is type(ctl).kernel


# ------------------------------------------------------------------ closed loops
OFFSETS = {"planar3": [0.3, -0.5, 0.4], "ur5": [0.0, -1.2, 1.4, -1.0, -1.4, 0.0]}


def _controllers(name):
    """Each law with gains for the arm (the UR5's shoulder carries about 10 times planar3's
    gravity torque, so its loop gains are larger); "pd" is the CMAC's R^-1 r loop alone
    (gamma = 0, kz = 0: Lam = 25 / 10 1/s and R^-1 = 50 / 20 N m s/rad on the UR5 / planar3),
    stiffer than the NN's and FAT's own feedback, so the bands below are conservative."""
    heavy = name == "ur5"
    kv = 20.0 if heavy else 10.0
    cm = dict(Q11=150.0 if heavy else 60.0, Q12=-3.0, Q22=50.0 if heavy else 20.0)
    return {
        "octc": lambda arm: OCTCSerial().bind(arm),
        "lewis_nn": lambda arm: LewisNNSerial(variant="b", lam=5.0, kv=kv, f=50.0, g=20.0, kappa=0.01, kz=0.01),
        "fat": lambda arm: FATSerial(lam=5.0, kd=kv, q_m=0.05, q_c=0.05, q_g=0.002, omega_n=1.5),
        "cmac": lambda arm: CMACSerial(**cm, gamma=200.0, kz=2.0),
        "pd": lambda arm: CMACSerial(**cm, gamma=0.0, kz=0.0),
    }


# The UR5's wrist 3 moves 1e-4 kg m^2 in the shipped model: with any loop gain that tracks the
# shoulder, its pole (R^-1 / M_66 = 2e5 1/s for R^-1 = 20) is far beyond RK4's stability at
# 1 ms.  A geared arm's reflected rotor inertia (gear ratio about 100) removes that stiffness.
ARMS = {"planar3": {}, "ur5": {"rotor_inertia": [0.4, 0.4, 0.4, 0.1, 0.1, 0.1]}}


def _track(name, law, t_final=8.0):
    import neuroarm as na
    from neuroarm.references.models import JointSinusoid

    arm = arm_from_urdf(name, **ARMS[name])
    ref = JointSinusoid(offset=OFFSETS[name], amplitude=0.3, omega=1.5)
    ctl = _controllers(name)[law](arm)
    res = na.simulate(arm, ctl, ref, t_final=t_final, dt=1e-3, log_states="all")  # the weights' bound below
    assert res.ok, res.message
    late = res.t >= t_final - 3.0
    return arm, ctl, ref, res, float(np.sqrt(np.mean(np.sum(res.error[late] ** 2, axis=1))))


# Bands on the RMS of ||e|| over the last 3 s of 8 s (rad), from runs of these settings: the
# exact-model OCTC converges exponentially (Theorem 2: below 1e-6 within seconds); each
# adaptive law must beat the "pd" loop by the factor given.  Measured ratios (planar3 / UR5):
# CMAC 0.012 / 0.017, Lewis NN (b) 0.02 / 0.23, FAT 0.03 / 0.16 (the pd loop: 0.164 / 0.027 rad).
BANDS = {"octc": 1e-6, "cmac": 0.1, "lewis_nn": 0.5, "fat": 0.5}


def _check_band(name, law):
    arm, ctl, ref, res, rms = _track(name, law)
    if law == "octc":
        assert rms < BANDS[law]
        V = ctl.diagnostics(res)["lyapunov_V"]
        assert np.all(np.diff(V) <= 1e-12 * V[0])  # (37): V never increases under the exact model
    else:
        rms_pd = _track(name, "pd")[-1]
        assert rms < BANDS[law] * rms_pd, (rms, rms_pd)
        assert np.all(np.isfinite(res.xc)) and np.abs(res.xc).max() < 1e4
    return arm, ctl, ref


def _compiled_equals_python(arm, ctl, ref):
    import neuroarm as na

    kw = dict(t_final=0.03, dt=1e-3)
    assert_identical(na.simulate(arm, ctl, ref, **kw), na.simulate(arm, ctl, ref, engine="python", **kw))


@pytest.mark.parametrize("law", ("octc", "cmac"))
def test_planar3_tracks(law):
    _compiled_equals_python(*_check_band("planar3", law))


@pytest.mark.slow
@pytest.mark.parametrize("law", ("lewis_nn", "fat"))
def test_planar3_tracks_slow(law):
    _compiled_equals_python(*_check_band("planar3", law))


@pytest.mark.slow
@pytest.mark.parametrize("law", ("octc", "cmac", "lewis_nn", "fat"))
def test_ur5_tracks(law):
    _compiled_equals_python(*_check_band("ur5", law))


@pytest.mark.slow
@pytest.mark.parametrize("sid", ("arms/ur5-nn-payload", "arms/ur5-octc-payload", "arms/ur5-cmac-payload",
                                 "arms/panda-nn-payload", "arms/panda-octc-payload", "arms/panda-cmac-payload",
                                 "arms/planar3-fat"))
def test_arms_scenarios_meet_their_bands(sid):
    from neuroarm.scenarios import check_expected, load_scenario, run_scenario

    sc = load_scenario(sid)
    _, metrics = run_scenario(sc)
    assert check_expected(metrics, sc.config.expected) == [], sid

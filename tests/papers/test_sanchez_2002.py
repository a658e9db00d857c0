"""Sanchez, Perez & Ricalde (2002): the acceptance checks of the specification's section 12.

Sign convention: the paper's error is ``e = x_p - x_r`` (plant minus reference);
``SimResult.error`` is the opposite, so these tests form ``q - q_ref`` themselves.
"""

import math

import numpy as np
import pytest

from neuroarm import ExpSinusoid, PulseTrain, arm_from_preset, simulate
from neuroarm.controllers.sanchez import (DEFAULT_OMEGA, PRINTED_OMEGA, PRINTED_ORDER, SanchezHORNN, c_factor,
                                          control_weight, default_network, ideal_world, law_terms, optimal_feedback,
                                          running_cost, sanchez_step)
from neuroarm.plants import kernels as pk
from neuroarm.scenarios import check_expected, load_scenario, run_scenario, scenario_ids

ARM = arm_from_preset("cicese-2link")
HANG = (-math.pi / 2, 0.0)
PULSES = [PulseTrain(joint=1, amplitude=10.0, width=0.1, period=2.0, start=1.0, acts="input")]


def reference(offset=HANG):
    return ExpSinusoid(offset=offset, step=(0.78, 1.04), amplitude=(0.17, 2.18), rate=(2.0, 1.8), omega=(15.0, 3.5))


def run(controller=None, *, offset=HANG, q0=HANG, dt=5e-4, t_final=15.0, pulses=True, **kw):
    return simulate(ARM, controller or SanchezHORNN(), reference(offset), t_final=t_final, dt=dt, q0=q0,
                    disturbance=PULSES if pulses else (), **kw)


def peaks(r):
    e = r.q - r.q_ref
    return (np.abs(e).max(axis=0), np.abs(r.tau).max(axis=0), np.abs(r.qd - r.qd_ref).max(),
            r.diagnostics()["norm_W"][-1])


@pytest.fixture(scope="module")
def s1():
    return run()


# ---------------------------------------------------------------------- model and reference (checks 1-5)
def test_check1_inertia_matrix_values_and_definiteness():
    table = {0.0: [[1.835618, 0.123717], [0.123717, 0.095961]],
             math.pi / 2: [[1.780106, 0.095961], [0.095961, 0.095961]],
             math.pi: [[1.724594, 0.068205], [0.068205, 0.095961]]}
    for q2, D in table.items():
        assert np.allclose(ARM.mass_matrix([0.0, q2]), D, atol=1e-6, rtol=0)
    for q2 in np.linspace(-math.pi, math.pi, 101):
        ev = np.linalg.eigvalsh(ARM.mass_matrix([0.0, q2]))
        assert ev.min() > 0
        assert 0.1605 < np.linalg.det(ARM.mass_matrix([0.0, q2])) < 0.1620


def test_check2_printed_coriolis_gives_the_same_vector():
    p = ARM.parameters()
    rng = np.random.default_rng(1)
    for q2, qd1, qd2 in rng.uniform(-5, 5, size=(50, 3)):
        h = p[pk.M2] * p[pk.L1] * p[pk.LC2] * math.sin(q2)
        printed = np.array([[-2 * h * qd2, -h * qd2], [h * qd1, 0.0]])  # spec 5.1, non-Christoffel
        qd = np.array([qd1, qd2])
        C = ARM.coriolis_matrix([0.0, q2], qd)
        assert np.allclose(printed @ qd, C @ qd, atol=1e-12, rtol=0)
        Dd = ARM.mass_matrix_dot([0.0, q2], qd)
        assert abs(qd @ (Dd - 2 * printed) @ qd) < 1e-12
        assert np.allclose(Dd - 2 * C, -(Dd - 2 * C).T, atol=1e-12)  # the plant uses the skew form


def test_check3_gravity():
    assert np.allclose(ARM.gravity(HANG), 0.0, atol=1e-12)
    assert np.allclose(ARM.gravity([0.0, 0.0]), [27.61527, 0.605081], atol=1e-5)
    rng = np.random.default_rng(2)
    for q in rng.uniform(-3, 3, size=(20, 2)):
        fd = [(ARM.potential_energy(q + h) - ARM.potential_energy(q - h)) / 2e-6 for h in (np.array([1e-6, 0]),
                                                                                          np.array([0, 1e-6]))]
        assert np.allclose(ARM.gravity(q), fd, atol=1e-7)


def test_check4_energy_conserved_without_input():
    from scipy.integrate import solve_ivp

    p = ARM.parameters()

    def f(t, s):
        a1, a2 = pk.accelerations(p, s[0], s[1], s[2], s[3], 0.0, 0.0)
        return [s[2], s[3], a1, a2]

    def energy(s):
        return 0.5 * s[2:] @ ARM.mass_matrix(s[:2]) @ s[2:] + ARM.potential_energy(s[:2])

    s0 = np.array([0.3, 1.0, 0.5, -1.0])
    sol = solve_ivp(f, (0, 5), s0, method="DOP853", rtol=1e-13, atol=1e-13)
    drift = abs(energy(sol.y[:, -1]) - energy(s0)) / abs(energy(s0))
    assert drift < 1e-8


def test_check5_reference_table_and_derivatives():
    ref = reference()
    table = {0.5: ((-1.362989, 0.641744), (1.293001, 3.159495), (-3.12741, 0.87217)),
             1.0: ((-0.800770, 0.229787), (-0.951896, -5.718347), (-27.54586, -5.77203)),
             2.0: ((-0.958762, 2.472229), (0.393343, 5.752301), (37.79217, -17.54529))}
    for t, (q, qd, qdd) in table.items():
        got = ref.evaluate(t, ARM)
        assert np.allclose(got[0][0], q, atol=1e-5)
        assert np.allclose(got[1][0], qd, atol=1e-5)
        assert np.allclose(got[2][0], qdd, atol=1e-5)
    q0, qd0, qdd0 = ref.evaluate(0.0, ARM)
    assert np.allclose(q0[0], HANG) and np.allclose(qd0, 0) and np.allclose(qdd0, 0)
    t = np.linspace(0.1, 15, 200)
    h = 1e-5
    qp, qdp, _ = ref.evaluate(t + h, ARM)
    qm, qdm, _ = ref.evaluate(t - h, ARM)
    _, qd, qdd = ref.evaluate(t, ARM)
    assert np.allclose((qp - qm) / (2 * h), qd, atol=1e-5)
    assert np.allclose((qdp - qdm) / (2 * h), qdd, atol=1e-5)


# ---------------------------------------------------------------------- control-law algebra (checks 6, 7, 10)
def test_kernel_equals_numpy_law():
    """The compiled kernel's torque and state derivative equal (P-26), (R-1), (P-20) in numpy."""
    rng = np.random.default_rng(4)
    for ctl in (SanchezHORNN(), SanchezHORNN(network=default_network().model_copy(update={"omega": PRINTED_OMEGA}),
                                             state_order=PRINTED_ORDER, weight_norm="frobenius")):
        cp = ctl.parameters(ARM)
        net = ctl.network
        order = list(ctl.state_order)
        for _ in range(20):
            x = rng.normal(size=24)
            ref = rng.normal(size=6)
            tau = np.empty(2)
            dx = np.full(24, np.nan)
            sanchez_step(cp, 0.3, x, ref, tau, dx)
            xp = x[:4][order]
            xr = ref[:4][order]
            fr = ref[2:6][order]
            W = x[8:].reshape(4, 4)
            terms = law_terms(net, ctl.mu, x[4:8], xp, xr, fr, W, norm=ctl.weight_norm)
            assert np.allclose(tau, terms["u"], rtol=1e-12, atol=1e-9)
            assert np.allclose(dx[4:8], net.rhs(x[4:8], W, tau), rtol=1e-12, atol=1e-9)
            assert np.allclose(dx[8:], net.weight_rate(xp - xr, x[4:8]).ravel(), rtol=1e-12, atol=1e-12)
            assert np.all(np.isnan(dx[:4]))  # the kernel writes only the controller part


def test_check6_printed_omega_with_permuted_order_is_equivalent(s1):
    net = default_network()
    assert np.array_equal(net.omega_pinv(), net.omega_matrix().T)
    printed = SanchezHORNN(network=net.model_copy(update={"omega": PRINTED_OMEGA}), state_order=PRINTED_ORDER)
    r = run(printed)
    assert r.ok
    assert np.max(np.abs(r.q - s1.q)) < 1e-9
    assert np.max(np.abs(r.qd - s1.qd)) < 1e-9


def test_check10_running_cost_positive_and_u2_optimal():
    net = default_network()
    rng = np.random.default_rng(6)
    for _ in range(500):
        e = rng.normal(size=4)
        e *= rng.uniform(1e-3, 5.0) / np.linalg.norm(e)
        W = rng.normal(size=(4, 4))
        W *= rng.uniform(0, 10.0) / np.linalg.norm(W, 2)
        xr = rng.normal(scale=2, size=4)
        assert running_cost(net, 85.0, e, W, xr + e, xr) > 0
        c = c_factor(W, 0.45, 0.5)
        u2 = law_terms(net, 85.0, xr, xr + e, xr, np.zeros(4), W)["u2"]
        assert np.allclose(optimal_feedback(net, 85.0, e, c), u2, rtol=1e-13, atol=1e-13)
        R = control_weight(net, 85.0, c)
        assert np.allclose(R, np.eye(2) / (85.0 * c))


# ---------------------------------------------------------------------- ideal world (checks 8, 9)
def _ideal_checks(res, lam):
    e = res["e"]
    assert np.max(np.abs(res["Vdot"] - res["Vdot_lie"])) < 1e-10
    assert np.max(res["Vdot"] - res["bound"]) <= 1e-12  # (P-25) at every sample
    assert np.max(np.abs(res["J"] - 2 * res["beta"] * res["V0"])) < 1e-9 * 2 * res["V0"]
    return np.linalg.norm(e[-1]) / np.linalg.norm(e[0])


def test_check8_ideal_world_full_actuation():
    res = ideal_world()
    assert _ideal_checks(res, 5.0) < 0.1


def test_check8_ideal_world_paper_gains_short():
    res = ideal_world(lam=150.0, mu=85.0, t_final=0.5, n_samples=251)
    assert _ideal_checks(res, 150.0) < 0.1


@pytest.mark.slow
def test_check8_ideal_world_paper_gains_2s():
    res = ideal_world(lam=150.0, mu=85.0, t_final=2.0)
    assert _ideal_checks(res, 150.0) < 0.1


def test_check9_underactuated_ideal_world_breaks_the_proof():
    res = ideal_world(omega=np.array(DEFAULT_OMEGA))
    assert np.max(res["Vdot"] - res["bound"]) > 1.0
    assert abs(res["J"][-1] - 2 * res["V0"]) > 1e-3 * 2 * res["V0"]


# ---------------------------------------------------------------------- robot closed loop (checks 11-19)
def test_check11_13_s1_bands(s1):
    e, tau, ed, w15 = peaks(s1)
    assert s1.ok
    assert e[0] <= 0.02 and e[1] <= 0.045
    assert 85 <= tau[0] <= 95 and 6 <= tau[1] <= 8
    assert ed <= 0.25
    assert 0.09 <= w15 <= 0.14


def test_check13_pulse_is_cancelled(s1):
    quiet = run(pulses=False, t_final=1.2)
    i = int(round(1.05 / 5e-4))
    assert s1.t[i] == pytest.approx(1.05) and quiet.t[i] == pytest.approx(1.05)
    drop = quiet.tau[i, 0] - s1.tau[i, 0]
    assert 8.0 <= drop <= 11.0
    assert s1.tau[i, 0] == pytest.approx(4.80, abs=0.05)


def test_check12_golden_values_without_perturbation():
    r = run(pulses=False, dt=2.5e-4)
    nW = r.diagnostics()["norm_W"]
    golden = {5: ((-0.84746, -1.08449), (0.00926, 0.00238), (43.98, 3.54), 0.0337),
              10: ((-0.90899, 0.07727), (0.00334, -0.02929), (66.32, 4.78), 0.0732),
              15: ((-0.95220, 2.74882), (-0.00329, -0.00837), (74.81, 0.35), 0.1125)}
    for t, (q, eq, tau, w) in golden.items():
        i = int(round(t / 2.5e-4))
        assert r.t[i] == pytest.approx(t)
        assert np.allclose(r.q[i], q, atol=2e-4)
        assert np.allclose(r.q[i] - r.q_ref[i], eq, atol=2e-4)
        assert abs(r.tau[i, 0] - tau[0]) <= 1.0 and abs(r.tau[i, 1] - tau[1]) <= 0.2
        assert abs(nW[i] - w) <= 2e-3


def test_check14_s2():
    e, tau, ed, _ = peaks(run(offset=(1.57, 1.57), q0=(1.57, 1.57)))
    assert e[0] <= 0.03 and e[1] <= 0.045
    assert 95 <= tau[0] <= 110 and tau[1] <= 8


def test_check15_s0_offset_persists(s1):
    r = run(offset=(1.57, 1.57))
    e = r.q - r.q_ref
    assert np.max(np.abs(e[:, 0] + math.pi)) < 0.02
    assert np.max(np.abs(e[:, 1] + math.pi / 2)) < 0.05
    assert np.abs(r.qd - r.qd_ref).max() <= 0.25
    assert np.allclose(np.abs(r.tau).max(0), np.abs(s1.tau).max(0), rtol=0.01)


def test_check16_frozen_weights_change_nothing(s1):
    r = run(SanchezHORNN(adapt=False))
    assert np.all(r.xc[:, 4:] == 0.0)
    e0, t0, _, _ = peaks(s1)
    e1, t1, _, _ = peaks(r)
    assert np.allclose(e1, e0, rtol=0.01) and np.allclose(t1, t0, rtol=0.01)


def test_check17_printed_omega_natural_order_blows_up():
    ctl = SanchezHORNN(network=default_network().model_copy(update={"omega": PRINTED_OMEGA}))
    r = run(ctl, t_final=0.1, bound=1e6)
    blew = (not r.ok) or np.abs(r.tau).max() > 1e6
    assert blew and r.t_stop <= 0.1


def test_check18_step_size_and_sampling(s1):
    fine = run(dt=2.5e-4)
    assert np.max(np.abs(fine.q[-1] - s1.q[-1])) < 1e-4
    zoh = run(control_period=5e-4)
    e, tau, ed, _ = peaks(zoh)
    assert zoh.ok and e[0] <= 0.02 and e[1] <= 0.045 and 85 <= tau[0] <= 95 and 6 <= tau[1] <= 8
    slow = run(control_period=1e-3)
    assert slow.status == "diverged" and slow.t_stop < 15.0


def test_check19_deterministic(s1):
    again = run()
    assert np.array_equal(again.x_stop, s1.x_stop)
    a = SanchezHORNN(w0_seed=3).initial_state(ARM, HANG, (0, 0))
    b = SanchezHORNN(w0_seed=3).initial_state(ARM, HANG, (0, 0))
    assert np.array_equal(a, b) and np.any(a[4:] != 0)


def test_compiled_equals_python_engine():
    kw = dict(t_final=0.05, dt=5e-4)
    a = run(**kw)
    b = run(engine="python", **kw)
    assert np.max(np.abs(a.x_stop - b.x_stop)) < 1e-12
    assert np.max(np.abs(a.tau - b.tau)) < 1e-9


def test_closed_loop_state_layout(s1):
    assert s1.xc.shape[1] == 20
    assert SanchezHORNN().n_states(ARM) == 20
    assert np.allclose(s1.xc[0, :4], [*HANG, 0.0, 0.0])  # x(0) = x_p(0)


@pytest.mark.parametrize("sid", [i for i in scenario_ids() if i.startswith("sanchez-2002/")])
def test_scenario_files_meet_their_bands(sid):
    sc = load_scenario(sid)
    assert sc.config.source.get("paper") and sc.config.expected
    _, metrics = run_scenario(sc)
    assert check_expected(metrics, sc.config.expected) == []


def test_reproduction_is_registered():
    from neuroarm.reproduce import load_all

    assert "sanchez-2002" in load_all()


@pytest.mark.slow
def test_reproduction_writes_figures_and_report(tmp_path):
    from neuroarm.reproduce import load_all

    report = load_all()["sanchez-2002"](tmp_path)
    text = report.read_text()
    assert "## What the paper's set-up does" in text
    for name in ("s1", "s2", "s0-as-printed", "s1-frozen-weights", "s1-sampled-0.5ms", "s1-sampled-1ms"):
        assert f"[{name}]" in text
    assert "| diverged |" in text and "no:" not in text
    for fig in ("fig1_positions", "fig2_torques", "fig3_perturbation", "fig4_errors"):
        assert (tmp_path / f"{fig}.png").stat().st_size > 1000

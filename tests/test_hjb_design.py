"""Theorem 1 of Kim & Lewis (2000): weights -> K, Lam, R, and the Riccati identity (28).

Acceptance checks 1-6 of the specification.
"""

import numpy as np
import pytest

from neuroarm import arm_from_preset
from neuroarm.controllers.hjb_design import hjb_design
from neuroarm.errors import DesignError

D1 = dict(Q11=30.0, Q12=-3.0, Q22=30.0)
D2 = dict(Q11=[[120.0, 20.0], [20.0, 80.0]], Q12=[[-10.0, -2.0], [-2.0, -8.0]], Q22=[[30.0, 0.0], [0.0, 40.0]])


def test_d2_reproduces_the_spec_numbers():  # check 1
    d = hjb_design(**D2)
    np.testing.assert_allclose(d.K, [[10, 2], [2, 8]], atol=1e-12)
    np.testing.assert_allclose(d.Lam, np.array([[1030, -20], [-20, 860]]) / 171, atol=1e-9)
    np.testing.assert_allclose(d.R, np.diag([1 / 30, 1 / 40]), atol=1e-12)
    np.testing.assert_allclose(d.eig_Q, [28.8979, 38.4159, 73.1270, 129.5591], atol=1e-4)
    np.testing.assert_allclose(d.eig_K, [6.7639, 11.2361], atol=1e-4)
    np.testing.assert_allclose(d.eig_Lam, [5.0157, 6.0370], atol=1e-4)
    assert d.lyapunov_residual < 1e-10
    assert np.max(np.abs(d.Lam.T @ d.K + d.K @ d.Lam - d.Q11)) < 1e-10
    assert d.condition_33


def test_d1_diagonal_design():  # checks 1, 3
    d = hjb_design(**D1)
    np.testing.assert_allclose(d.K, 3 * np.eye(2), atol=1e-14)
    np.testing.assert_allclose(d.Lam, 5 * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(d.Rinv, 30 * np.eye(2))
    np.testing.assert_allclose(d.eig_Q, [27, 27, 33, 33], atol=1e-12)
    assert d.condition_33


@pytest.mark.parametrize("weights", [D1, D2])
def test_definiteness_and_hurwitz(weights):  # check 3
    d = hjb_design(**weights)
    assert d.eig_Q[0] > 0 and d.eig_K[0] > 0 and d.eig_Lam[0] > 0
    assert np.all(np.linalg.eigvals(-d.Lam).real < 0)


def test_rejections_name_the_condition():  # check 2
    with pytest.raises(DesignError, match="Q12 must be symmetric"):
        hjb_design(30.0, [[-3.0, -1.0], [0.0, -3.0]], 30.0)
    with pytest.raises(DesignError, match=r"K = .*positive definite.*-3"):
        hjb_design(30.0, 3.0, 30.0)  # Q > 0 but K = -3 I
    with pytest.raises(DesignError, match=r"Q = .*positive definite.*-2"):
        hjb_design(1.0, -3.0, 1.0)  # eig(Q) = 1 +- 3
    with pytest.raises(DesignError, match="Q11 must be symmetric"):
        hjb_design([[30.0, 1.0], [0.0, 30.0]], -3.0, 30.0)
    with pytest.raises(DesignError, match="Q22 must be symmetric"):
        hjb_design(30.0, -3.0, [[30.0, 1.0], [0.0, 30.0]])
    with pytest.raises(DesignError, match="shape"):
        hjb_design(np.ones((3, 3)), -3.0, 30.0, n=2)


def test_condition_33_reported_false_when_only_sufficient_condition_fails():  # check 2
    d = hjb_design(np.diag([100.0, 1.0]), -np.diag([5.0, 0.1]), np.eye(2))
    assert d.eig_Q[0] > 0
    assert not d.condition_33  # 1 > 25 / 1 fails although Q > 0


def _riccati_residual(arm, d, q, qd, vm):
    M = arm.mass_matrix(q)
    Minv = np.linalg.inv(M)
    n = 2
    A = np.block([[-d.Lam, np.eye(n)], [np.zeros((n, n)), -Minv @ vm]])
    B = np.vstack([np.zeros((n, n)), Minv])
    P = np.block([[d.K, np.zeros((n, n))], [np.zeros((n, n)), M]])
    Pdot = np.zeros((4, 4))
    Pdot[2:, 2:] = arm.mass_matrix_dot(q, qd)
    return Pdot + P @ A + A.T @ P + d.Q - P @ B @ d.Rinv @ B.T @ P, B, P


@pytest.mark.parametrize("weights", [D1, D2])
def test_riccati_residual_vanishes_with_christoffel_factorisation(weights):  # checks 4, 5
    arm = arm_from_preset("lewis-2link")
    d = hjb_design(**weights)
    rng = np.random.default_rng(1)
    worst = 0.0
    worst_bad = 0.0
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-3, 3, 2)
        res, B, P = _riccati_residual(arm, d, q, qd, arm.coriolis_matrix(q, qd))
        worst = max(worst, float(np.max(np.abs(res))))
        np.testing.assert_allclose(B.T @ P, np.hstack([np.zeros((2, 2)), np.eye(2)]), atol=1e-14)
        # the common non-Christoffel factorisation with the same V_m qd
        h = 2.3 * np.sin(q[1])
        bad = h * np.array([[-2 * qd[1], -qd[1]], [qd[0], 0.0]])
        np.testing.assert_allclose(bad @ qd, arm.coriolis_matrix(q, qd) @ qd, atol=1e-12)
        res_bad, _, _ = _riccati_residual(arm, d, q, qd, bad)
        worst_bad = max(worst_bad, float(np.max(np.abs(res_bad))))
    assert worst < 1e-10
    assert worst_bad >= 1.0


def test_skew_symmetry():  # check 6
    arm = arm_from_preset("lewis-2link")
    rng = np.random.default_rng(2)
    for _ in range(100):
        q, qd, x = rng.uniform(-3, 3, (3, 2))
        N = arm.mass_matrix_dot(q, qd) - 2 * arm.coriolis_matrix(q, qd)
        assert abs(x @ N @ x) < 1e-12

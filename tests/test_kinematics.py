"""Planar two-link kinematics: forward and inverse maps, Jacobian and its derivative, errors."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from neuroarm.errors import KinematicsError
from neuroarm.kinematics import (check_singularity, elbow_position, forward_kinematics, inverse_kinematics,
                                 jacobian, jacobian_dot)
from neuroarm.kinematics import kernels as kk

GEOMETRIES = {"lewis": (1.0, 1.0), "painter": (0.140, 0.120)}


def _reachable_points(rng, l1, l2, n):
    lo, hi = abs(l1 - l2), l1 + l2
    margin = 0.02 * (hi - lo)
    rho = rng.uniform(max(lo + margin, 0.02 * hi), hi - margin, size=n)
    phi = rng.uniform(-np.pi, np.pi, size=n)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=1)


@pytest.mark.parametrize("geom", GEOMETRIES)
@pytest.mark.parametrize("elbow", [1, -1])
def test_ik_fk_round_trip(geom, elbow, rng):
    l1, l2 = GEOMETRIES[geom]
    pts = _reachable_points(rng, l1, l2, 300)
    q = inverse_kinematics(l1, l2, pts, elbow)
    assert q.shape == pts.shape
    assert_allclose(forward_kinematics(l1, l2, q), pts, rtol=0, atol=1e-12)
    # the branch: elbow +1 gives q2 in [0, pi], -1 gives [-pi, 0]
    assert np.all(elbow * q[:, 1] >= 0) and np.all(np.abs(q[:, 1]) <= np.pi)
    # one point at a time gives the same angles
    for p, qi in zip(pts[:10], q[:10]):
        assert_allclose(inverse_kinematics(l1, l2, p, elbow), qi, rtol=0, atol=1e-15)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_fk_ik_recovers_joint_angles(geom, rng):
    l1, l2 = GEOMETRIES[geom]
    q = np.stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(0.1, np.pi - 0.1, 200)], axis=1)
    for elbow, sign in ((1, 1.0), (-1, -1.0)):
        qq = q * [1.0, sign]
        back = inverse_kinematics(l1, l2, forward_kinematics(l1, l2, qq), elbow)
        wrapped = np.angle(np.exp(1j * (back - qq)))
        assert_allclose(wrapped, 0.0, rtol=0, atol=1e-9)


def test_forward_kinematics_values():
    assert_allclose(forward_kinematics(1.0, 1.0, [0.0, np.pi / 2]), [1.0, 1.0], rtol=0, atol=1e-15)
    assert_allclose(forward_kinematics(0.14, 0.12, [np.pi / 2, 0.0]), [0.0, 0.26], rtol=0, atol=1e-15)
    assert_allclose(elbow_position(0.14, [np.pi, 1.0]), [-0.14, 0.0], rtol=0, atol=1e-15)
    assert_allclose(kk.forward(1.0, 1.0, 0.3, 0.4), forward_kinematics(1.0, 1.0, [0.3, 0.4]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_jacobian_is_derivative_of_fk(geom, rng):
    l1, l2 = GEOMETRIES[geom]
    h = 1e-6
    for q in rng.uniform(-np.pi, np.pi, size=(100, 2)):
        fd = np.stack([(forward_kinematics(l1, l2, q + h * e) - forward_kinematics(l1, l2, q - h * e)) / (2 * h)
                       for e in np.eye(2)], axis=1)
        j = jacobian(l1, l2, q)
        assert_allclose(j, fd, rtol=0, atol=1e-9 * (l1 + l2))
        assert_allclose(np.linalg.det(j), l1 * l2 * np.sin(q[1]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_jacobian_dot_is_time_derivative(geom, rng):
    l1, l2 = GEOMETRIES[geom]
    h = 1e-6
    for q, qd in zip(rng.uniform(-np.pi, np.pi, size=(100, 2)), rng.uniform(-4, 4, size=(100, 2))):
        fd = (jacobian(l1, l2, q + h * qd) - jacobian(l1, l2, q - h * qd)) / (2 * h)
        assert_allclose(jacobian_dot(l1, l2, q, qd), fd, rtol=0, atol=1e-8 * (l1 + l2) * np.abs(qd).max())


def test_task_to_joint_kernel(rng):
    """q = IK(p), qd = J^-1 pd, qdd = J^-1 (pdd - Jdot qd): the map the task references use."""
    l1, l2 = GEOMETRIES["lewis"]
    out = np.empty(6)
    for p in _reachable_points(rng, l1, l2, 20):
        pd, pdd = rng.normal(size=2), rng.normal(size=2)
        det = kk.task_to_joint(l1, l2, 1.0, p[0], p[1], pd[0], pd[1], pdd[0], pdd[1], out)
        q, qd, qdd = out[:2], out[2:4], out[4:]
        assert_allclose(q, inverse_kinematics(l1, l2, p, 1), rtol=0, atol=1e-15)
        j = jacobian(l1, l2, q)
        assert_allclose(det, np.linalg.det(j), rtol=1e-12)
        assert_allclose(j @ qd, pd, rtol=0, atol=1e-12 * max(1.0, np.abs(qd).max()))
        assert_allclose(j @ qdd + jacobian_dot(l1, l2, q, qd) @ qd, pdd, rtol=0,
                        atol=1e-11 * max(1.0, np.abs(qdd).max(), np.abs(qd).max() ** 2))
    det = kk.task_to_joint(l1, l2, 1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, out)
    assert np.isnan(det) and np.all(np.isnan(out))


@pytest.mark.parametrize("geom, point, annulus", [("lewis", (3.0, 0.0), "0..2"), ("painter", (0.01, 0.0), "0.02..0.26"),
                                                  ("painter", (0.2, -0.2), "0.02..0.26")])
def test_unreachable_point_named(geom, point, annulus):
    l1, l2 = GEOMETRIES[geom]
    with pytest.raises(KinematicsError) as err:
        inverse_kinematics(l1, l2, [[0.1, 0.1], point], 1)
    msg = str(err.value)
    assert f"({point[0]:.4g}, {point[1]:.4g})" in msg
    assert "point 1" in msg
    assert annulus in msg and "annulus" in msg


def test_bad_elbow_rejected():
    with pytest.raises(KinematicsError, match="elbow"):
        inverse_kinematics(1.0, 1.0, [1.0, 1.0], 0)


def test_check_singularity():
    with pytest.raises(KinematicsError) as err:
        check_singularity(1e-3, 0.05)
    assert "sin q2" in str(err.value) and "singular" in str(err.value)
    with pytest.raises(KinematicsError, match="circle point 2"):
        check_singularity([1.0, 2.0, np.pi - 0.01], 0.05, "circle point")
    with pytest.raises(KinematicsError):
        check_singularity(-0.02, 0.05)
    check_singularity(np.linspace(0.1, np.pi - 0.1, 50), 0.05)  # no error away from q2 = 0, pi
    check_singularity(0.06, 0.05)

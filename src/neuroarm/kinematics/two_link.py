"""Planar two-link kinematics: forward map, Jacobian and its derivative, inverse kinematics."""

from __future__ import annotations

import numpy as np

from neuroarm.errors import KinematicsError
from neuroarm.kinematics import kernels as k


def forward_kinematics(l1: float, l2: float, q) -> np.ndarray:
    """End-point position, shape (2,) or (N, 2) for q of shape (2,) or (N, 2), m."""
    q = np.asarray(q, dtype=float)
    q1, q2 = q[..., 0], q[..., 1]
    return np.stack([l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2)], axis=-1)


def elbow_position(l1: float, q) -> np.ndarray:
    """Elbow (joint 2) position, shape (..., 2), m."""
    q = np.asarray(q, dtype=float)
    return np.stack([l1 * np.cos(q[..., 0]), l1 * np.sin(q[..., 0])], axis=-1)


def jacobian(l1: float, l2: float, q) -> np.ndarray:
    """Jacobian dp/dq, shape (2, 2); ``det J = l1 l2 sin q2``."""
    j = k.jacobian.py_func(l1, l2, float(q[0]), float(q[1]))
    return np.array(j).reshape(2, 2)


def jacobian_dot(l1: float, l2: float, q, qd) -> np.ndarray:
    """dJ/dt along the motion, shape (2, 2)."""
    j = k.jacobian_dot.py_func(l1, l2, float(q[0]), float(q[1]), float(qd[0]), float(qd[1]))
    return np.array(j).reshape(2, 2)


def inverse_kinematics(l1: float, l2: float, p, elbow: int = 1) -> np.ndarray:
    """Joint angles reaching the point ``p`` on the chosen elbow branch.

    Parameters
    ----------
    l1, l2 : float
        Link lengths, m.
    p : (2,) or (N, 2) array_like
        Target point(s), m.
    elbow : {+1, -1}
        +1 gives ``q2`` in [0, pi], -1 gives ``q2`` in [-pi, 0].

    Returns
    -------
    q : (2,) or (N, 2) ndarray, rad

    Raises
    ------
    KinematicsError
        If any point lies outside the reachable annulus ``|l1 - l2| <= rho <= l1 + l2``;
        the message names the point and the annulus.
    """
    if elbow not in (1, -1):
        raise KinematicsError(f"elbow must be +1 or -1; got {elbow}")
    pts = np.ascontiguousarray(np.atleast_2d(np.asarray(p, dtype=float)))
    out = np.empty_like(pts)
    ok = np.empty(len(pts), dtype=np.bool_)
    k.inverse_many(float(l1), float(l2), pts, float(elbow), out, ok)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        x, y = pts[i]
        raise KinematicsError(
            f"point {i} ({x:.4g}, {y:.4g}) m is outside the reachable annulus "
            f"{abs(l1 - l2):.4g}..{l1 + l2:.4g} m")
    return out[0] if np.ndim(p) == 1 else out


def check_singularity(q2, min_abs_sin: float, what: str = "configuration") -> None:
    """Raise :class:`KinematicsError` where ``|sin q2| < min_abs_sin`` (near a singular Jacobian)."""
    s = np.abs(np.sin(np.atleast_1d(q2)))
    bad = np.flatnonzero(s < min_abs_sin)
    if bad.size:
        i = int(bad[0])
        raise KinematicsError(
            f"{what} {i} has |sin q2| = {s[i]:.3g} < {min_abs_sin}: the Jacobian is near singular "
            f"(q2 = {float(np.atleast_1d(q2)[i]):.4g} rad); keep the path away from the workspace boundary")

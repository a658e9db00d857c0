"""Compiled planar two-link kinematics (scalar kernels)."""

import math

from numba import njit

from neuroarm._jit import kernel


@kernel
def forward(l1, l2, q1, q2):
    """End-point position ``(x, y)`` in m."""
    return l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)


@kernel
def jacobian(l1, l2, q1, q2):
    """Entries ``(J11, J12, J21, J22)`` of dp/dq, m/rad."""
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    return -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12


@kernel
def jacobian_dot(l1, l2, q1, q2, qd1, qd2):
    """Entries of dJ/dt along the motion, m/(rad s)."""
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    w12 = qd1 + qd2
    return (-l1 * c1 * qd1 - l2 * c12 * w12, -l2 * c12 * w12,
            -l1 * s1 * qd1 - l2 * s12 * w12, -l2 * s12 * w12)


@kernel
def inverse(l1, l2, x, y, elbow):
    """Joint angles for the end point ``(x, y)`` on the elbow branch ``elbow`` (+1: q2 >= 0).

    Returns ``(q1, q2, ok)``; ``ok`` is False when the point is outside the reachable annulus
    by more than 1e-12 in cos q2 (then the angles are NaN).
    """
    d = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if d > 1.0 + 1e-12 or d < -1.0 - 1e-12:
        return math.nan, math.nan, False
    d = min(1.0, max(-1.0, d))
    q2 = math.atan2(elbow * math.sqrt(1.0 - d * d), d)
    q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return q1, q2, True


@kernel
def task_to_joint(l1, l2, elbow, x, y, xd, yd, xdd, ydd, out):
    """Map a task-space point with velocity and acceleration to joint space.

    ``out`` (6,) receives ``q1, q2, qd1, qd2, qdd1, qdd2``:
    q = IK(p), qd = J^-1 pd, qdd = J^-1 (pdd - Jdot qd).  Returns ``det J`` (0 or NaN flags trouble).
    """
    q1, q2, ok = inverse(l1, l2, x, y, elbow)
    if not ok:
        for i in range(6):
            out[i] = math.nan
        return math.nan
    j11, j12, j21, j22 = jacobian(l1, l2, q1, q2)
    det = j11 * j22 - j12 * j21
    qd1 = (j22 * xd - j12 * yd) / det
    qd2 = (j11 * yd - j21 * xd) / det
    a11, a12, a21, a22 = jacobian_dot(l1, l2, q1, q2, qd1, qd2)
    bx = xdd - (a11 * qd1 + a12 * qd2)
    by = ydd - (a21 * qd1 + a22 * qd2)
    out[0] = q1
    out[1] = q2
    out[2] = qd1
    out[3] = qd2
    out[4] = (j22 * bx - j12 * by) / det
    out[5] = (j11 * by - j21 * bx) / det
    return det


@njit(cache=True)
def inverse_many(l1, l2, pts, elbow, q, ok):
    """Inverse kinematics of every row of ``pts`` (N, 2) into ``q`` (N, 2) and ``ok`` (N,); cached."""
    for i in range(pts.shape[0]):
        q1, q2, good = inverse(l1, l2, pts[i, 0], pts[i, 1], elbow)
        q[i, 0] = q1
        q[i, 1] = q2
        ok[i] = good

"""Desired trajectories: published test vectors, derivative consistency, rest-to-rest moves,
workspace checks."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from neuroarm.errors import ConfigError, KinematicsError
from neuroarm.kinematics import forward_kinematics
from neuroarm.plants import arm_from_preset
from neuroarm.references import (ExpSinusoid, JointPath, JointSinusoid, Quintic, TaskCircle, TaskPath,
                                 reference_from_dict)

LEWIS = arm_from_preset("lewis-2link")
CICESE = arm_from_preset("cicese-2link")
PAINTER = arm_from_preset("painter-2dof")

# sanchez-2002 section 7 with the S1 offsets
SANCHEZ = ExpSinusoid(offset=(-np.pi / 2, 0.0), step=(0.78, 1.04), amplitude=(0.17, 2.18), rate=(2.0, 1.8),
                      omega=(15.0, 3.5))


def _random_cubic_path(rng, n_seg, n_axes, centre, size):
    breaks = np.cumsum(np.concatenate([[0.3], rng.uniform(0.4, 0.8, n_seg)]))
    coefs = rng.uniform(-size, size, size=(n_seg, n_axes, 4))
    coefs[:, :, 0] += np.asarray(centre)
    return breaks, coefs


def _task_path(rng):
    breaks, coefs = _random_cubic_path(rng, 3, 2, (1.0, 0.9), 0.08)
    return TaskPath(breaks=tuple(breaks), coefficients=tuple(tuple(tuple(c) for c in seg) for seg in coefs))


def _joint_path(rng):
    breaks, coefs = _random_cubic_path(rng, 3, 2, (0.2, 1.0), 0.5)
    return JointPath(breaks=tuple(breaks), coefficients=tuple(tuple(tuple(c) for c in seg) for seg in coefs))


def _cases():
    rng = np.random.default_rng(7)
    return {
        "joint_sine": (JointSinusoid(offset=(0.1, -0.4), amplitude=(0.3, 0.7), omega=(2.0, 5.0), phase=(0.2, 1.0)),
                       LEWIS, (0.0, 3.0)),
        "exp_sine": (SANCHEZ, CICESE, (0.0, 3.0)),
        "circle_slow": (TaskCircle(center=(1.0, 1.0), radius=0.05, omega=np.pi), LEWIS, (0.0, 2.0)),
        "circle_fast": (TaskCircle(center=(1.0, 1.0), radius=0.05, omega=4 * np.pi), LEWIS, (0.0, 0.5)),
        "circle_painter": (TaskCircle(center=(0.12, 0.1), radius=0.03, omega=2.0, phase=0.4, elbow=-1), PAINTER,
                           (0.0, 3.2)),
        "quintic": (Quintic(q_start=(0.1, 0.5), q_end=(-0.6, 1.4), t_start=0.2, duration=1.3), LEWIS, (0.2, 1.5)),
        "joint_path": (_joint_path(rng), LEWIS, None),
        "task_path": (_task_path(rng), LEWIS, None),
    }


CASES = _cases()


# ---------------------------------------------------------------------------- test vectors
@pytest.mark.parametrize("omega, qd0, qdd0", [
    (np.pi, (0.000197, -0.157286), (-0.469420, 0.492860)),
    (4 * np.pi, (0.000787, -0.629145), (-7.510713, 7.885761)),
])
def test_circle_test_vectors(omega, qd0, qdd0):
    """kim-lewis-2000 section 8.1, slow and fast circles at t = 0."""
    ref = TaskCircle(center=(1.0, 1.0), radius=0.05, omega=omega)
    q, qd, qdd = ref.evaluate(0.0, LEWIS)
    assert q.shape == (1, 2)
    assert_allclose(q[0], [0.0500216, 1.5195239], rtol=0, atol=1e-7)
    assert_allclose(qd[0], qd0, rtol=0, atol=1e-6)
    assert_allclose(qdd[0], qdd0, rtol=0, atol=1e-6)


def test_circle_ranges_over_a_period():
    """kim-lewis-2000 section 8.1: q_d1 in [-0.050, 0.050], q_d2 in [1.499, 1.640]; fast peaks."""
    ref = TaskCircle(center=(1.0, 1.0), radius=0.05, omega=4 * np.pi)
    q, qd, qdd = ref.evaluate(np.linspace(0, 0.5, 2001), LEWIS)
    assert -0.0505 <= q[:, 0].min() <= -0.0495 and 0.0495 <= q[:, 0].max() <= 0.0505
    assert 1.4985 <= q[:, 1].min() <= 1.4995 and 1.6395 <= q[:, 1].max() <= 1.6405
    assert_allclose(np.abs(qd).max(axis=0), [0.63, 0.89], atol=0.006)
    assert_allclose(np.abs(qdd).max(axis=0), [8.3, 11.2], atol=0.06)


@pytest.mark.parametrize("name", ["circle_slow", "circle_fast", "circle_painter", "task_path"])
def test_task_reference_follows_its_path(name):
    ref, arm, _ = CASES[name]
    t = np.linspace(0.0, 3.0, 301)
    q, _, _ = ref.evaluate(t, arm)
    p = forward_kinematics(arm.l1, arm.l2, q)
    if isinstance(ref, TaskCircle):
        th = ref.omega * t + ref.phase
        target = np.stack([ref.center[0] + ref.radius * np.sin(th), ref.center[1] + ref.radius * np.cos(th)], 1)
    else:
        rp = ref.parameters(arm)
        breaks = np.asarray(ref.breaks)
        coefs = np.asarray(ref.coefficients)
        tc = np.clip(t, breaks[0], breaks[-1])
        seg = np.clip(np.searchsorted(breaks, tc, side="right") - 1, 0, len(breaks) - 2)
        tau = tc - breaks[seg]
        target = np.stack([np.polyval(coefs[s, :, ::-1].T, x) for s, x in zip(seg, tau)])
        assert rp[0] == 4  # task-space polynomial kind
    assert_allclose(p, target, rtol=0, atol=1e-12)
    assert np.all(q[:, 1] * ref.elbow > 0)


@pytest.mark.parametrize("name", list(CASES))
def test_derivatives_match_finite_differences(name):
    ref, arm, span = CASES[name]
    if span is None:
        b = np.asarray(ref.breaks)
        # interior points of every segment, away from the joins (the random pieces are not C2 there)
        t = np.concatenate([np.linspace(b[i] + 0.01, b[i + 1] - 0.01, 15) for i in range(len(b) - 1)])
    else:
        t = np.linspace(span[0] + 0.01, span[1] - 0.01, 40)
    h = 1e-5
    q, qd, qdd = ref.evaluate(t, arm)
    qp, qdp, _ = ref.evaluate(t + h, arm)
    qm, qdm, _ = ref.evaluate(t - h, arm)
    assert_allclose((qp - qm) / (2 * h), qd, rtol=0, atol=1e-6)
    assert_allclose((qdp - qdm) / (2 * h), qdd, rtol=0, atol=1e-6)
    # the check is not vacuous: the reference moves
    assert np.abs(qd).max() > 0.05 and np.abs(qdd).max() > 0.05


def test_exp_sinusoid_table():
    """sanchez-2002 section 7, offsets (-pi/2, 0)."""
    table = {0.5: ((-1.362989, 0.641744), (1.293001, 3.159495), (-3.12741, 0.87217)),
             1.0: ((-0.800770, 0.229787), (-0.951896, -5.718347), (-27.54586, -5.77203)),
             2.0: ((-0.958762, 2.472229), (0.393343, 5.752301), (37.79217, -17.54529))}
    for t, (q_e, qd_e, qdd_e) in table.items():
        q, qd, qdd = SANCHEZ.evaluate(t, CICESE)
        assert_allclose(q[0], q_e, rtol=0, atol=1e-6)
        assert_allclose(qd[0], qd_e, rtol=0, atol=1e-6)
        assert_allclose(qdd[0], qdd_e, rtol=0, atol=1e-5)
    q, qd, qdd = SANCHEZ.evaluate(0.0, CICESE)
    assert_allclose(q[0], [-np.pi / 2, 0.0], rtol=0, atol=1e-15)
    assert np.all(qd == 0.0) and np.all(qdd == 0.0)


def test_exp_sinusoid_peaks():
    """sanchez-2002 section 7: peaks over 0-15 s |qd_r| <= (2.80, 7.63), |qdd_r| <= (38.7, 27.6)."""
    _, qd, qdd = SANCHEZ.evaluate(np.linspace(0, 15, 30001), CICESE)
    assert_allclose(np.abs(qd).max(axis=0), [2.80, 7.63], atol=0.006)
    assert_allclose(np.abs(qdd).max(axis=0), [38.7, 27.6], atol=0.06)


def test_joint_sinusoid_values():
    ref = JointSinusoid(offset=0.1, amplitude=(0.3, 0.7), omega=(2.0, 5.0), phase=(0.2, 1.0))
    t = 0.7
    q, qd, qdd = ref.evaluate(t, LEWIS)
    th = np.array([2.0, 5.0]) * t + [0.2, 1.0]
    a, w = np.array([0.3, 0.7]), np.array([2.0, 5.0])
    # Within 4 ulp of each term's scale (offset + amplitude, a w, a w^2): near a zero crossing a
    # relative bound would only test that two codes round w t + phase the same way.
    ulp = np.finfo(float).eps
    assert np.all(np.abs(q[0] - (0.1 + a * np.sin(th))) <= 4 * ulp * (0.1 + a))
    assert np.all(np.abs(qd[0] - a * w * np.cos(th)) <= 4 * ulp * a * w)
    assert np.all(np.abs(qdd[0] + a * w ** 2 * np.sin(th)) <= 4 * ulp * a * w ** 2)


# ---------------------------------------------------------------------------- point to point
def test_quintic_rest_to_rest_and_hold():
    q0, q1, t0, dur = np.array([0.1, 0.5]), np.array([-0.6, 1.4]), 0.2, 1.3
    ref = Quintic(q_start=tuple(q0), q_end=tuple(q1), t_start=t0, duration=dur)
    q, qd, qdd = ref.evaluate([0.0, 0.1, t0, t0 + dur, t0 + dur + 0.5, 10.0], LEWIS)
    for i in range(3):  # before and at the start
        assert_allclose(q[i], q0, rtol=0, atol=1e-12)
        assert_allclose(qd[i], 0.0, rtol=0, atol=1e-12)
        assert_allclose(qdd[i], 0.0, rtol=0, atol=1e-12)
    for i in range(3, 6):  # at the end and after
        assert_allclose(q[i], q1, rtol=0, atol=1e-12)
        assert_allclose(qd[i], 0.0, rtol=0, atol=1e-12)
        assert_allclose(qdd[i], 0.0, rtol=0, atol=1e-12)
    # the symmetric time law passes the midpoint half way, at the peak speed 15/8 dq/T
    qm, qdm, qddm = ref.evaluate(t0 + dur / 2, LEWIS)
    assert_allclose(qm[0], 0.5 * (q0 + q1), rtol=0, atol=1e-12)
    assert_allclose(qdm[0], 15 / 8 * (q1 - q0) / dur, rtol=1e-12)
    assert_allclose(qddm[0], 0.0, rtol=0, atol=1e-12)
    # monotone between the ends
    qs, _, _ = ref.evaluate(np.linspace(t0, t0 + dur, 200), LEWIS)
    assert np.all(np.diff(qs[:, 0]) <= 0) and np.all(np.diff(qs[:, 1]) >= 0)


def test_joint_path_holds_outside_its_breaks(rng):
    ref = _joint_path(rng)
    b = np.asarray(ref.breaks)
    c = np.asarray(ref.coefficients)
    q, qd, qdd = ref.evaluate([b[0] - 0.2, b[0], b[-1], b[-1] + 1.0], LEWIS)
    assert_allclose(q[0], c[0, :, 0], rtol=0, atol=1e-15)
    assert_allclose(q[1], c[0, :, 0], rtol=0, atol=1e-15)
    end = [np.polyval(c[-1, i, ::-1], b[-1] - b[-2]) for i in range(2)]
    assert_allclose(q[2], end, rtol=0, atol=1e-12)
    assert_allclose(q[3], end, rtol=0, atol=1e-12)
    assert np.all(qd[[0, 3]] == 0.0) and np.all(qdd[[0, 3]] == 0.0)


# ---------------------------------------------------------------------------- workspace
def test_circle_outside_workspace_raises():
    ref = TaskCircle(center=(1.9, 0.5), radius=0.3, omega=np.pi)
    with pytest.raises(KinematicsError) as err:
        ref.parameters(LEWIS)
    assert "annulus" in str(err.value)
    with pytest.raises(KinematicsError):
        ref.evaluate(0.0, LEWIS)
    with pytest.raises(KinematicsError, match="annulus"):
        TaskCircle(center=(0.3, 0.0), radius=0.05).parameters(PAINTER)


def test_circle_near_singularity_raises():
    ref = TaskCircle(center=(1.99, 0.0), radius=0.0099)  # reachable, but |sin q2| drops to 0.02
    with pytest.raises(KinematicsError, match="singular"):
        ref.parameters(LEWIS)
    # with the check disabled it is accepted
    TaskCircle(center=(1.99, 0.0), radius=0.0099, min_abs_sin_q2=0.0).parameters(LEWIS)


def test_task_path_outside_workspace_raises():
    coefs = (((2.5, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),)
    with pytest.raises(KinematicsError):
        TaskPath(breaks=(0.0, 1.0), coefficients=coefs).parameters(LEWIS)


def test_path_shape_errors():
    with pytest.raises(ConfigError, match="breaks"):
        JointPath(breaks=(0.0, 1.0, 0.5), coefficients=(((0.0,), (0.0,)), ((0.0,), (0.0,)))).parameters(LEWIS)
    with pytest.raises(ConfigError, match="coefficients"):
        JointPath(breaks=(0.0, 1.0), coefficients=(((0.0,),),)).parameters(LEWIS)
    with pytest.raises(ConfigError, match="reference.q_start"):
        Quintic(q_start=(0.0, 0.0, 0.0), q_end=(1.0, 1.0), duration=1.0).parameters(LEWIS)
    with pytest.raises(ConfigError, match="reference.type"):
        reference_from_dict({"type": "spiral"})
    with pytest.raises(ConfigError, match="reference.radius"):
        reference_from_dict({"type": "circle", "radius": -1.0})


def test_reference_from_dict_round_trip():
    for ref, _, _ in CASES.values():
        again = reference_from_dict(ref.model_dump(mode="json"))
        assert again == ref

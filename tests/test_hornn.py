"""The HORNN identifier component: activations, high-order terms, Lipschitz bound, learning law,
and the compiled helpers against the numpy reference."""

import numpy as np
import pytest

from neuroarm.approximators import HORNN
from neuroarm.approximators.hornn import activation, feature
from neuroarm.controllers.sanchez import spectral_norm_sq
from neuroarm.errors import ConfigError


def test_first_order_tanh_features_and_rhs():
    net = HORNN()  # the paper's network: n = L = 4, tanh(0.45 x), A = -150 I, Gamma = 0.5 I
    x = np.array([0.3, -1.2, 2.0, -0.1])
    assert np.allclose(net.features(x), np.tanh(0.45 * x), rtol=0, atol=1e-15)
    W = np.arange(16.0).reshape(4, 4) / 10
    u = np.array([1.5, -2.0])
    om = np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]])
    assert np.array_equal(net.omega_matrix(), om)
    expected = -150 * x + W @ (0.5 * np.tanh(0.45 * x)) + om @ u
    assert np.allclose(net.rhs(x, W, u), expected, rtol=1e-14, atol=1e-12)
    assert np.allclose(net.omega_pinv(), om.T)
    assert net.lipschitz() == pytest.approx(0.45)


def test_shifted_sigmoid_range_and_lipschitz():
    net = HORNN(activation="sigmoid", slope=2.0, epsilon=0.05)
    v = np.linspace(-20, 20, 2001)
    s = net.sigmoid(v)
    assert s.min() >= 0.05 and s.max() <= 1.05
    assert net.sigmoid(0.0) == pytest.approx(0.55)
    assert net.lipschitz() == pytest.approx(0.5)  # beta_s / 4


@pytest.mark.parametrize("activation_kind", ["tanh", "sigmoid"])
def test_lipschitz_bound_holds_on_random_pairs(activation_kind):
    rng = np.random.default_rng(3)
    terms = ((1, 0, 0), (0, 2, 0), (1, 1, 1), (0, 0, 3), (2, 0, 1))
    for net in (HORNN(n_states=3, activation=activation_kind, slope=0.8, epsilon=0.1, omega=((0.0,), (0.0,), (1.0,))),
                HORNN(n_states=3, activation=activation_kind, slope=0.8, epsilon=0.1, terms=terms, gamma=1.0,
                      omega=((0.0,), (0.0,), (1.0,)))):
        a, b = rng.normal(scale=3, size=(2, 5000, 3))
        ratio = np.linalg.norm(net.features(a) - net.features(b), axis=1) / np.linalg.norm(a - b, axis=1)
        assert ratio.max() <= net.lipschitz() + 1e-12
        assert ratio.max() > 0.2 * net.lipschitz()  # the bound is not vacuous


def test_high_order_terms_and_compiled_feature():
    terms = ((1, 0, 0, 0), (0, 2, 0, 0), (1, 1, 0, 1), (0, 0, 3, 0), (0, 1, 0, 2))
    rng = np.random.default_rng(7)
    for kind in ("tanh", "sigmoid"):
        net = HORNN(activation=kind, slope=0.7, epsilon=0.02, terms=terms, gamma=0.5)
        assert net.n_terms == 5 and not net.first_order
        x = rng.normal(size=4)
        s = net.sigmoid(x)
        z = net.features(x)
        assert z[2] == pytest.approx(s[0] * s[1] * s[3], rel=1e-14)
        assert z[3] == pytest.approx(s[2] ** 3, rel=1e-14)
        hp = net.pack()
        perm = np.array([2, 0, 3, 1], dtype=float)
        block = np.concatenate([perm, hp])  # permutation at 0, network block at 4
        src = np.concatenate([[9.0, 9.0], x, [9.0]])
        for k in range(5):
            assert feature(block, 4, k, src, 2, -1) == pytest.approx(z[k], rel=1e-14)
        # reading through the permutation: y_j = src[off + perm[j]]
        zp = net.features(x[perm.astype(int)])
        for k in range(5):
            assert feature(block, 4, k, src, 2, 0) == pytest.approx(zp[k], rel=1e-14)
        assert activation(0 if kind == "tanh" else 1, 0.7, 0.02, x[0]) == pytest.approx(s[0], rel=1e-15)


def test_learning_law_trace_identity():
    """Spec check 7: with dW/dt = e z^T Gamma and dW~/dt = -dW/dt, tr(dW~/dt^T W~) = -e^T W~ Gamma z(x)."""
    net = HORNN()
    rng = np.random.default_rng(11)
    for _ in range(50):
        e, x = rng.normal(size=(2, 4))
        Wt = rng.normal(size=(4, 4))
        dWt = -net.weight_rate(e, x)
        lhs = np.trace(dWt.T @ Wt)
        rhs = -e @ Wt @ net.Gamma() @ net.features(x)
        assert abs(lhs - rhs) <= 1e-12 * max(1.0, abs(rhs))
    # the plus sign on W-hat: the rate is +e z^T Gamma
    e = np.array([1.0, 0, 0, 0])
    x = np.array([1.0, 0, 0, 0])
    assert net.weight_rate(e, x)[0, 0] == pytest.approx(0.5 * np.tanh(0.45))


def test_spectral_norm_kernel():
    rng = np.random.default_rng(5)
    cases = [np.zeros((4, 4)), np.eye(4), np.diag([3.0, 3.0, 1.0, 0.0]), np.outer(rng.normal(size=4), rng.normal(size=4)),
             1e-6 * rng.normal(size=(4, 4))]
    cases += [rng.normal(scale=s, size=(4, 4)) for s in (0.01, 1.0, 10.0) for _ in range(20)]
    for W in cases:
        got = spectral_norm_sq(*W.ravel())
        want = np.linalg.norm(W, 2) ** 2
        assert abs(got - want) <= 1e-10 * max(want, 1e-300) + 1e-300, (W, got, want)


def test_invalid_networks_rejected():
    with pytest.raises((ValueError, ConfigError)):
        HORNN(omega=((1.0, 0.0), (1.0, 0.0), (0.0, 0.0), (0.0, 0.0)))  # rank 1
    with pytest.raises((ValueError, ConfigError)):
        HORNN(terms=((0, 0, 0, 0),))
    with pytest.raises((ValueError, ConfigError)):
        HORNN(a=-1.0)

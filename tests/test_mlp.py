"""Two-layer perceptron of the Lewis NN controller (painter-2dof spec 7.2)."""

import numpy as np
import pytest

from neuroarm.approximators.mlp import MLP, sigmoid_and_slope


def test_shapes_and_forward():
    net = MLP(n_in=11, n_hidden=10, n_out=2)
    rng = np.random.default_rng(3)
    V = rng.normal(size=(11, 10))
    W = rng.normal(size=(10, 2))
    x = rng.normal(size=11)
    assert net.n_weights == 130
    h = net.hidden(V, x)
    assert h.shape == (10,)
    np.testing.assert_allclose(net.forward(W, V, x), W.T @ (1 / (1 + np.exp(-(V.T @ x)))), rtol=1e-14)
    Wu, Vu = net.unpack(np.concatenate([W.ravel(), V.ravel()]))
    np.testing.assert_array_equal(Wu, W)
    np.testing.assert_array_equal(Vu, V)


@pytest.mark.parametrize("sig", ["lewis", "paper"])
@pytest.mark.parametrize("alpha", [1.0, 2.5])
def test_slope_is_the_derivative(sig, alpha):
    net = MLP(sigmoid=sig, alpha=alpha)
    z = np.linspace(-6, 6, 41)
    h = 1e-6
    fd = (net.sigma(z + h) - net.sigma(z - h)) / (2 * h)
    np.testing.assert_allclose(net.sigma_prime(z), fd, rtol=1e-7, atol=1e-10)
    for zi in z:
        s, sp = sigmoid_and_slope(zi, alpha, net.sign)
        assert abs(s - net.sigma(zi)) < 1e-15 and abs(sp - net.sigma_prime(zi)) < 1e-15


def test_sign_conventions():
    assert MLP(sigmoid="lewis").sigma(3.0) > 0.5  # increasing logistic
    assert MLP(sigmoid="paper").sigma(3.0) < 0.5  # the paper's printed, decreasing form
    np.testing.assert_allclose(MLP(sigmoid="paper").sigma(0.7), MLP().sigma(-0.7), rtol=1e-15)
    assert sigmoid_and_slope(-1e6, 1.0, 1.0) == (0.0, 0.0)  # no overflow


def test_initial_V_is_the_spec_generator():
    V = MLP().initial_V(seed=0)
    np.testing.assert_array_equal(V, np.random.default_rng(0).uniform(-0.1, 0.1, size=(11, 10)))

"""The CMAC approximator (Kim & Lewis 2000, Section II.A) and its compiled features (check 9)."""

import numpy as np
import pytest

from neuroarm.approximators import CMAC


def test_paper_configuration_test_vectors():  # check 9
    c = CMAC()
    assert c.n_cells == 81 and c.partitions == (3, 3, 3, 3)
    phi0 = c.features(np.zeros(4))
    assert phi0.shape == (81,) and np.argmax(phi0) == 40 and phi0[40] == 1.0
    assert phi0.sum() == pytest.approx((1 + 2 * np.exp(-1)) ** 4, rel=1e-14)
    assert phi0.sum() == pytest.approx(9.077319, abs=1e-6)  # not normalised
    phi = c.features([0.3, 1.2, 0.5, -0.7])
    assert np.all((phi > 0) & (phi <= 1))
    assert phi.sum() == pytest.approx(5.427717, abs=1e-6)
    assert np.argmax(phi) == 48 and phi.max() == pytest.approx(0.625002, abs=1e-6)
    assert phi[0] == pytest.approx(1.405426e-4, rel=1e-6)
    assert phi[40] == pytest.approx(0.1033122, rel=1e-6)
    assert phi[80] == pytest.approx(0.0254765, rel=1e-5)


def test_kronecker_order():
    c = CMAC()
    x = np.array([0.3, 1.2, 0.5, -0.7])
    mu = c.factors(x)
    phi = c.features(x)
    for j1, j2, j3, j4 in [(0, 0, 0, 0), (1, 2, 0, 1), (2, 2, 2, 2), (0, 1, 2, 0)]:
        k = 27 * j1 + 9 * j2 + 3 * j3 + j4
        assert phi[k] == pytest.approx(mu[0][j1] * mu[1][j2] * mu[2][j3] * mu[3][j4], rel=1e-15)


@pytest.mark.parametrize("shape", ["gaussian", "triangular", "rectangular"])
@pytest.mark.parametrize("normalize", [False, True])
def test_compiled_features_match_numpy(shape, normalize):
    c = CMAC(centers=[(-1.0, 0.0, 1.0), (-2.0, -0.5, 0.5, 2.0), (0.0, 1.0)], widths=[(1.0, 0.7, 1.3),
             (1.5, 1.0, 1.0, 2.0), (0.8, 0.8)], shape=shape, normalize=normalize)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(c.features_compiled(x), c.features(x), rtol=1e-14, atol=1e-300)
    assert c.n_cells == 24


def test_shapes_and_normalisation():
    tri = CMAC(centers=[(0.0, 1.0)], widths=1.0, shape="triangular")
    np.testing.assert_allclose(tri.features([0.25]), [0.75, 0.25])
    rect = CMAC(centers=[(0.0, 1.0)], widths=1.0, shape="rectangular")
    np.testing.assert_array_equal(rect.features([0.5]), [0.0, 1.0])  # half-open [c - s/2, c + s/2)
    np.testing.assert_array_equal(rect.features([5.0]), [0.0, 0.0])
    norm = CMAC(normalize=True)
    assert norm.features(np.array([0.3, 1.2, 0.5, -0.7])).sum() == pytest.approx(1.0, rel=1e-14)
    assert CMAC(centers=[(0.0, 1.0)], shape="rectangular", normalize=True).features([9.0]).sum() == 0.0


def test_output_and_validation():
    c = CMAC()
    W = np.arange(162.0).reshape(81, 2)
    x = np.array([0.1, -0.2, 0.3, 0.4])
    np.testing.assert_allclose(c(x, W), W.T @ c.features(x))
    with pytest.raises(ValueError):
        CMAC(centers=[(0.0, 0.0, 1.0)])
    with pytest.raises(ValueError):
        CMAC(widths=-1.0)
    with pytest.raises(ValueError):
        c.features([0.0, 0.0])

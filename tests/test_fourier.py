"""Fourier-series basis of the FAT controller (painter-2dof spec 6.3)."""

import numpy as np
import pytest

from neuroarm.approximators.fourier import FourierBasis, fourier_term


def test_basis_entries_and_size():
    b = FourierBasis(k=2, omega_n=1.5)
    assert b.size == 5
    t = 0.7
    z = b.z(t)
    expect = [1.0, np.cos(1.5 * t), np.sin(1.5 * t), np.cos(3.0 * t), np.sin(3.0 * t)]
    np.testing.assert_allclose(z, expect, rtol=0, atol=1e-15)
    assert b.z(np.linspace(0, 1, 7)).shape == (7, 5)


def test_compiled_term_matches_basis():
    b = FourierBasis(k=3, omega_n=0.9)
    for t in (0.0, 0.37, 12.5):
        z = b.z(t)
        got = []
        for j in range(b.size):
            c, s = fourier_term((j + 1) // 2, b.omega_n, t)
            got.append(s if (j > 0 and j % 2 == 0) else c)
        np.testing.assert_allclose(got, z, rtol=0, atol=1e-15)


def test_kronecker_layout():
    b = FourierBasis(k=1, omega_n=1.0)
    Z = b.matrix_basis(0.4, 2)
    z = b.z(0.4)
    assert Z.shape == (6, 2)
    np.testing.assert_array_equal(Z[:3, 0], z)
    np.testing.assert_array_equal(Z[3:, 1], z)
    assert not Z[3:, 0].any() and not Z[:3, 1].any()
    # Z a = a (x) z
    a = np.array([0.3, -1.2])
    np.testing.assert_allclose(Z @ a, np.kron(a, z), atol=1e-15)


def test_fit_recovers_a_representable_function():
    b = FourierBasis(k=2, omega_n=2.0)
    w = np.array([0.5, -1.0, 0.25, 0.0, 2.0])
    t = np.linspace(0, 5, 400)
    np.testing.assert_allclose(b.fit(t, b.evaluate(w, t)), w, atol=1e-10)


def test_orthogonal_over_a_period():
    b = FourierBasis(k=3, omega_n=2.0)
    n = 4000
    t = np.arange(n) * (2 * np.pi / b.omega_n) / n
    G = b.z(t).T @ b.z(t) / n
    np.testing.assert_allclose(G, np.diag([1.0] + [0.5] * 6), atol=1e-12)


def test_rejects_bad_configuration():
    with pytest.raises(Exception):
        FourierBasis(k=-1)
    with pytest.raises(Exception):
        FourierBasis(omega_n=0.0)

"""The rigid-arm interface every plant implements."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from neuroarm.config import StrictModel


class RigidArm(StrictModel):
    """An n-DOF rigid arm ``M(q) qdd + C(q, qd) qd + g(q) + F(qd) + tau_d = tau``.

    Subclasses give the matrices as numpy arrays (shapes below) for analysis and tests, and
    the flat parameter vector plus compiled kernels the closed-loop engine runs.
    """

    @property
    @abstractmethod
    def n_dof(self) -> int:
        """Number of joints."""

    @abstractmethod
    def parameters(self) -> np.ndarray:
        """Flat float64 parameter vector read by the compiled kernels."""

    @abstractmethod
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (n_dof, n_dof), kg m^2, symmetric positive definite."""

    @abstractmethod
    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, qd), shape (n_dof, n_dof), N m s, Christoffel factorisation."""

    @abstractmethod
    def mass_matrix_dot(self, q, qd) -> np.ndarray:
        """dM/dt along the motion, shape (n_dof, n_dof)."""

    @abstractmethod
    def gravity(self, q) -> np.ndarray:
        """g(q), shape (n_dof,), N m."""

    @abstractmethod
    def friction(self, qd) -> np.ndarray:
        """F(qd), shape (n_dof,), N m."""

    @abstractmethod
    def potential_energy(self, q) -> float:
        """Potential energy in J (zero reference arbitrary but fixed)."""

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - g - F), shape (n_dof,), rad/s^2."""
        q, qd, tau = (np.asarray(a, dtype=float) for a in (q, qd, tau))
        rhs = tau - self.coriolis_matrix(q, qd) @ qd - self.gravity(q) - self.friction(qd)
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M qdd + C qd + g + F, shape (n_dof,), N m."""
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        return self.mass_matrix(q) @ qdd + self.coriolis_matrix(q, qd) @ qd + self.gravity(q) + self.friction(qd)

    def kinetic_energy(self, q, qd) -> float:
        """0.5 qd^T M(q) qd in J."""
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

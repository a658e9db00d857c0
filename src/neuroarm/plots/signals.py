"""The signals the standard figures draw, as plain arrays (numpy only: no matplotlib here)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RunSignals:
    """What the standard figures draw, as plain arrays: (N,) time in s, (N, n) joint angles and
    their references in rad, commanded and applied torques in N m, and the (n,) torque limits.

    A :class:`~neuroarm.sim.SimResult` carries more; this is the part a figure process needs
    (see :mod:`neuroarm.plots.worker`), and it loads without the rest of neuroarm.
    """

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    torque_limit: np.ndarray

    @classmethod
    def of(cls, result) -> "RunSignals":
        if isinstance(result, cls):
            return result
        n = result.n_dof
        limit = result.plant.torque_limit() if result.plant is not None else np.full(n, np.inf)
        return cls(result.t, result.q, result.q_ref, result.tau_cmd, result.tau, np.asarray(limit, dtype=float))

    @property
    def n_dof(self) -> int:
        return self.q.shape[1]

    @property
    def error(self) -> np.ndarray:
        return self.q_ref - self.q

    def save(self, path) -> None:
        np.savez(path, **{f: getattr(self, f) for f in self.__dataclass_fields__})

    @classmethod
    def load(cls, path) -> "RunSignals":
        with np.load(path, allow_pickle=False) as z:
            return cls(**{f: z[f] for f in cls.__dataclass_fields__})

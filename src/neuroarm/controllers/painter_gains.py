"""Gain sets P, S and T of the painter-2dof specification (section 9.3) and a builder by short names.

* **P** paper-literal: the paper's ``Kd = 8``, ``Kv = 20``, unit FAT adaptation matrices;
  on the light MG996R arm the closed loop is stiff (poles near 1e5 1/s, needs a stiff integrator).
* **S** feedback scaled to the arm's inertia, the paper's adaptation matrices.
* **T** tuned: S with ``Q = 100 I`` (FAT) and ``kappa = 2`` (NN).
"""

from __future__ import annotations

from neuroarm.controllers.base import Controller
from neuroarm.controllers.fat import FATAdaptive
from neuroarm.controllers.lewis_nn import LewisNN
from neuroarm.errors import ConfigError

FAT_GAINS: dict[str, dict] = {
    "p": dict(kd=8.0, lam=5.0, q_m=1.0, q_c=1.0, q_g=1.0, omega_n=1.0, harmonics=1),
    "s": dict(kd=0.05, lam=20.0, q_m=1.0, q_c=1.0, q_g=1.0, omega_n=1.0, harmonics=1),
    "t": dict(kd=0.05, lam=20.0, q_m=100.0, q_c=100.0, q_g=100.0, omega_n=1.0, harmonics=1),
}
NN_GAINS: dict[str, dict] = {
    "p": dict(kv=20.0, lam=5.0, f=10.0, g=10.0, kappa=2.0, kz=1.0, zb=10.0),
    "s": dict(kv=0.05, lam=20.0, f=10.0, g=10.0, kappa=0.1, kz=0.01, zb=1.0),
    "t": dict(kv=0.05, lam=20.0, f=10.0, g=10.0, kappa=2.0, kz=0.01, zb=1.0),
}
KINDS = ("fat", "nn-a", "nn-b")
GAIN_SETS = ("p", "s", "t")


def painter_controller(kind: str, gains: str, **overrides) -> Controller:
    """The painter controller ``kind`` ("fat", "nn-a", "nn-b") with gain set ``gains`` ("p", "s", "t").

    Keyword overrides replace single fields (e.g. ``update_law="paper_literal"``).

    Raises
    ------
    ConfigError
        For an unknown kind or gain set.
    """
    kind, gains = str(kind).lower(), str(gains).lower()
    if kind not in KINDS:
        raise ConfigError(f"unknown painter controller {kind!r}; choose one of {', '.join(KINDS)}")
    if gains not in GAIN_SETS:
        raise ConfigError(f"unknown painter gain set {gains!r}; choose one of {', '.join(GAIN_SETS)}")
    if kind == "fat":
        return FATAdaptive(**{**FAT_GAINS[gains], **overrides})
    return LewisNN(variant=kind[-1], **{**NN_GAINS[gains], **overrides})

"""What every controller declares, and the registry scenarios load controllers from.

A controller is a frozen configuration.  From the arm it yields a flat parameter vector, its
number of states and their initial values; its compiled ``kernel`` is the control law and the
derivative of its states (for adaptive controllers the weight-tuning law), evaluated together
because they share features (a CMAC's receptive fields, an MLP's hidden layer)::

    kernel(cp, t, x, ref, tau_cmd, dx)

``x = [q (n), qd (n), xc (n_xc)]`` is the whole closed-loop state and ``ref = [q_d, qd_d, qdd_d]``
(3 n,).  The kernel writes ``tau_cmd`` (n,) N m and the controller part ``dx[2n:]`` of the state
derivative, and nothing else.  (Whole arrays rather than slices: each slice costs an atomic
reference count in compiled code, a third of a step's time for the small baselines.)
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from neuroarm.config import StrictModel, validate_model
from neuroarm.errors import ConfigError

CONTROLLERS: dict[str, type["Controller"]] = {}

LAZY_CONTROLLERS = {"serial_pd": "neuroarm.controllers.serial_baselines",
                    "serial_pd_gravity": "neuroarm.controllers.serial_baselines",
                    "serial_computed_torque": "neuroarm.controllers.serial_baselines",
                    "octc_n": "neuroarm.controllers.kim_lewis_nd", "cmac_n": "neuroarm.controllers.kim_lewis_nd",
                    "lewis_nn_n": "neuroarm.controllers.lewis_nn_nd", "fat_n": "neuroarm.controllers.fat_nd"}
"""Built-in controller types whose modules are imported when a scenario first names them."""


def register_controller(cls):
    """Class decorator: make a controller loadable from a scenario by its ``type`` name."""
    name = cls.model_fields["type"].default
    if name in CONTROLLERS and CONTROLLERS[name] is not cls:
        raise RuntimeError(f"controller type {name!r} registered twice")
    CONTROLLERS[name] = cls
    return cls


class Controller(StrictModel):
    """Base class.  Subclasses set ``type`` (a Literal default) and ``kernel``."""

    type: str
    kernel: ClassVar[Any] = None
    # unit suffix of each diagnostics() series in trajectory files, as in the other column
    # names ("nm" for N m, "kg_m2" for kg m^2, "1" dimensionless, "mixed" for a norm over
    # entries of different units); "norm_<block>" series look up the block name
    diagnostic_units: ClassVar[dict[str, str]] = {}
    inline_kernel: ClassVar[bool] = True
    """Inline the law at each of the engine loop's four call sites (small laws: fastest), or
    compile it once and call it (large laws: the compilation takes a quarter of the time)."""
    diagnostics_from_norms: ClassVar[bool] = False
    """Whether :meth:`diagnostics` needs nothing of the states but their norms
    (:meth:`norm_slices`) besides the arm's signals.  Runs of such a controller log the norms
    and not the states unless asked (``log_states = "all"``); the others log every state."""
    norm_diagnostics: ClassVar[bool] = True
    """Whether the ``norm_<name>`` series of :meth:`diagnostics` are those of :meth:`norm_slices`,
    in order: ``state_norm_max`` then comes from the engine's running maxima.  False for a
    controller with norms of its own (a spectral norm): the metrics then need its logged states."""

    def n_states(self, arm) -> int:
        """Number of controller states (weights, estimates, identifier states)."""
        return 0

    def parameters(self, arm) -> np.ndarray:
        """Flat float64 vector ``cp`` read by :attr:`kernel`."""
        raise NotImplementedError

    def initial_state(self, arm, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        """Controller state at t = 0, shape (n_states,)."""
        return np.zeros(self.n_states(arm))

    def state_blocks(self, arm) -> dict[str, tuple[slice, tuple[int, ...]]]:
        """Named parts of the controller state: name -> (slice into xc, shape)."""
        return {}

    def norm_slices(self, arm) -> dict[str, slice]:
        """The state norms a run logs, name -> the contiguous part of ``xc`` whose Euclidean norm
        it is; by default one per :meth:`state_blocks` entry."""
        return {name: sl for name, (sl, _) in self.state_blocks(arm).items()}

    def default_log_states(self) -> str:
        """What a run logs of the states unless told: ``"norms"`` (:attr:`diagnostics_from_norms`)
        or ``"all"``."""
        return "norms" if self.diagnostics_from_norms else "all"

    def diagnostics(self, result) -> dict[str, np.ndarray]:
        """Derived time series for a finished run (Lyapunov function, weight norms, ...); here
        ``norm_<name>`` for each of :meth:`norm_slices`."""
        return {f"norm_{name}": series for name, series in result.norm_series().items()}


def controller_from_dict(data: dict) -> Controller:
    """Build a controller from its configuration table (``type`` selects the class)."""
    import neuroarm.controllers  # noqa: F401  (registers the built-in controllers)
    from neuroarm.plugins import load_plugins

    load_plugins()

    kind = data.get("type") if isinstance(data, dict) else None
    if kind not in CONTROLLERS and kind in LAZY_CONTROLLERS:
        import importlib

        importlib.import_module(LAZY_CONTROLLERS[kind])
    if kind not in CONTROLLERS:
        names = ", ".join(sorted({*CONTROLLERS, *LAZY_CONTROLLERS}))
        raise ConfigError(
            f"controller.type: unknown controller {kind!r}; choose one of {names} "
            f"(or load a plugin with --import MODULE)")
    return validate_model(CONTROLLERS[kind], data, "controller")

"""Controllers: the baselines and the papers' controllers, each citing its equations.

Importing this package registers every built-in controller type for scenario loading.
"""

from neuroarm.controllers.base import CONTROLLERS, Controller, controller_from_dict, register_controller
from neuroarm.controllers.baselines import PD, ComputedTorque, PDGravity
from neuroarm.controllers import kim_lewis  # noqa: F401  (kim-lewis-2000: OCTC, CMAC controller)

__all__ = ["Controller", "CONTROLLERS", "register_controller", "controller_from_dict", "PD", "PDGravity",
           "ComputedTorque"]

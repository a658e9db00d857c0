"""neuroarm: neural-network adaptive control of robot manipulators.

Arm models, analytic references, a compiled closed-loop engine, baseline and published
controllers, paper scenarios as data, metrics and figures.
"""

__version__ = "0.1.0"

from neuroarm import metrics  # noqa: E402
from neuroarm.controllers import PD, ComputedTorque, PDGravity  # noqa: E402
from neuroarm.disturbances import ConstantTorque, ParameterChange, PulseTrain, SineTorque  # noqa: E402
from neuroarm.plants import TwoLinkArm, arm_from_preset  # noqa: E402
from neuroarm.references import ExpSinusoid, JointSinusoid, Quintic, TaskCircle, TaskPath  # noqa: E402
from neuroarm.sim import SimResult, simulate  # noqa: E402

__all__ = ["metrics", "simulate", "SimResult", "TwoLinkArm", "arm_from_preset", "PD", "PDGravity", "ComputedTorque",
           "JointSinusoid", "TaskCircle", "ExpSinusoid", "Quintic", "TaskPath", "SineTorque", "PulseTrain",
           "ConstantTorque", "ParameterChange"]

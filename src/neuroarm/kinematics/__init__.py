"""Forward and inverse kinematics, Jacobian and its derivative."""

from neuroarm.kinematics.two_link import (check_singularity, elbow_position, forward_kinematics,
                                          inverse_kinematics, jacobian, jacobian_dot)

__all__ = ["forward_kinematics", "elbow_position", "inverse_kinematics", "jacobian", "jacobian_dot",
           "check_singularity"]

"""Desired trajectories: joint sinusoids, the task-space circle, the Sanchez reference,
quintic point-to-point moves and piecewise-polynomial joint and task-space paths."""

from neuroarm.references.models import (REFERENCES, ExpSinusoid, JointPath, JointSinusoid, Quintic, Reference,
                                        TaskCircle, TaskPath, quintic_coefficients, reference_from_dict,
                                        register_reference)

__all__ = ["Reference", "REFERENCES", "register_reference", "JointSinusoid", "ExpSinusoid", "TaskCircle",
           "JointPath", "Quintic", "TaskPath", "quintic_coefficients", "reference_from_dict"]

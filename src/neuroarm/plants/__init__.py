"""Arm dynamics: the rigid-arm interface, the planar two-link arm and its parameter sets."""

from neuroarm.plants.base import RigidArm
from neuroarm.plants.two_link import PRESETS, TwoLinkArm, arm_from_preset

__all__ = ["RigidArm", "TwoLinkArm", "PRESETS", "arm_from_preset"]

"""Figures from a SimResult (matplotlib is imported here and nowhere in the core)."""

from neuroarm.plots.figures import (envelope, joint_tracking_figure, run_figures, save, torque_figure,
                                    tracking_error_figure)

__all__ = ["envelope", "tracking_error_figure", "torque_figure", "joint_tracking_figure", "run_figures", "save"]

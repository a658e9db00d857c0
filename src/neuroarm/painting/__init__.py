"""Painting with the 2-DOF painter arm (painter-2dof spec section 8).

A drawing (polyline JSON, SVG or picture) becomes strokes on a canvas, a time-parametrised
task-space path with pen lifts, joint references checked against the arm's limits, a
closed-loop simulation under a chosen controller and the ±1 N m torque limit, and a judged
result (distances of the ink to the desired strokes, coverage, spurious ink).

>>> from neuroarm.painting import paint, reference_drawing_path
>>> result = paint(reference_drawing_path(), "out", controller="computed-torque")  # doctest: +SKIP
"""

from importlib import resources
from pathlib import Path

from neuroarm.painting.judge import hausdorff_polylines, judge
from neuroarm.painting.plan import FeasibilityError, Plan, PlanSettings, check_plan, plan_drawing
from neuroarm.painting.render import ServoCalibration
from neuroarm.painting.run import PaintResult, default_controller, make_controller, paint
from neuroarm.painting.strokes import Canvas, Drawing, DrawingError, prepare_drawing, read_polyline_json


def reference_drawing_path(kind: str = "json") -> Path:
    """The reference drawing of spec section 8.7 (a 60 mm square and a 20 mm circle), as
    ``json`` (polyline) or ``svg``."""
    return Path(str(resources.files("neuroarm.painting") / "data" / f"reference_drawing.{kind}"))


__all__ = ["paint", "PaintResult", "Canvas", "Drawing", "DrawingError", "FeasibilityError", "Plan", "PlanSettings",
           "ServoCalibration", "check_plan", "plan_drawing", "prepare_drawing", "read_polyline_json", "judge",
           "hausdorff_polylines", "make_controller", "default_controller", "reference_drawing_path"]

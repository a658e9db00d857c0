"""``neuroarm paint INPUT``: the painting command, as a typer function.

The core's command line registers it with one line::

    app.command("paint")(paint_command)

Errors are printed on one line (``neuroarm: error: ...``) and end the command with exit status 2.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from neuroarm.errors import NeuroarmError


def _controller_help() -> str:
    from neuroarm.painting.run import controller_names, default_controller

    name, gains = default_controller()
    return (f"controller: {', '.join(controller_names())} (default {name}"
            + (f" with gains {gains})" if name != "computed-torque" else ")"))


def paint_command(
    input: Path = typer.Argument(..., help="drawing: polyline .json (canvas mm), .svg, or a .png/.jpg picture",
                                 show_default=False),
    controller: Optional[str] = typer.Option(None, "--controller", "-c", help="controller short name: "
                                             "computed-torque, or a painter controller (fat, nn-a, nn-b)"),
    gains: Optional[str] = typer.Option(None, "--gains", "-g", help="painter gain set: p, s or t (default t)"),
    fit: bool = typer.Option(False, "--fit", help="scale the drawing onto the canvas (keeps the aspect ratio)"),
    out: Path = typer.Option(Path("paint-out"), "--out", "-o", help="output directory"),
    no_animation: bool = typer.Option(False, "--no-animation", help="skip drawing.gif"),
    no_pen_lift: bool = typer.Option(False, "--no-pen-lift", help="travel with the pen down (no pen lift)"),
    picture_mode: str = typer.Option("outline", "--picture-mode", help="pictures: outline or centerline"),
    threshold: Optional[float] = typer.Option(None, "--threshold", help="pictures: grey level 0-255 below "
                                              "which a pixel is ink (default Otsu)"),
    servo_offset: tuple[float, float] = typer.Option((90.0, 90.0), "--servo-offset",
                                                     help="joint angle (deg) at each servo's centre"),
    pulse_range: tuple[float, float] = typer.Option((500.0, 2500.0), "--pulse-range",
                                                    help="servo pulse widths (us) at the ends of its travel"),
    servo_range: tuple[float, float] = typer.Option((-90.0, 90.0), "--servo-range",
                                                    help="servo travel (deg) the pulse range spans"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar and summary"),
) -> None:
    """Draw INPUT with the painter arm under its controller and the 1 N m torque limit.

    Writes DIR/canvas.png, DIR/metrics.json, DIR/joint_setpoints.csv and DIR/drawing.gif.
    """
    from dataclasses import replace

    from neuroarm.painting.plan import PlanSettings
    from neuroarm.painting.render import ServoCalibration
    from neuroarm.painting.run import STAGES, paint

    try:
        calibration = ServoCalibration(pulse_min_us=pulse_range[0], pulse_max_us=pulse_range[1],
                                       angle_min_deg=servo_range[0], angle_max_deg=servo_range[1],
                                       offset_deg=tuple(servo_offset))
        settings = replace(PlanSettings(), pen_lift=not no_pen_lift)
        if gains is not None:
            gains = gains.lower()
        kwargs = dict(controller=controller, gains=gains, fit=fit, animation=not no_animation, settings=settings,
                      picture_mode=picture_mode, threshold=threshold, calibration=calibration)
        if quiet:
            result = paint(input, out, **kwargs)
        else:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("{task.description:<11}"), BarColumn(), TimeElapsedColumn(),
                          transient=True) as bar:
                task = bar.add_task("starting", total=len(STAGES))
                seen: list[str] = []

                def progress(stage: str) -> None:
                    if seen:
                        bar.advance(task)
                    seen.append(stage)
                    bar.update(task, description=stage)

                result = paint(input, out, progress=progress, **kwargs)
                bar.update(task, completed=len(STAGES), description="done")
    except NeuroarmError as err:
        typer.echo(f"neuroarm: error: {' '.join(str(err).split())}", err=True)
        # SystemExit rather than typer.Exit: it keeps its status through callers that run the
        # app with standalone_mode=False (where click returns an Exit's code instead)
        sys.exit(2)
    m = result.metrics
    if not quiet:
        typer.echo(f"{m['input']}: Hausdorff {m['hausdorff_mm']:.3f} mm, mean {m['mean_error_mm']:.3f} mm, "
                   f"coverage {100 * m['coverage_1mm']:.1f} %, spurious {100 * m['spurious_1mm']:.2f} %, "
                   f"drawing {m['drawing_time_s']:.1f} s, status {m['status']} -> {out}")
    if m["status"] != "ok":
        typer.echo(f"neuroarm: error: the run did not finish cleanly: {m['status']} {m['message']}".rstrip(), err=True)
        sys.exit(1)


app = typer.Typer(add_completion=False, help="Painting with the 2-DOF painter arm.")


@app.callback()
def _group() -> None:
    """Painting with the 2-DOF painter arm."""


app.command("paint")(paint_command)


def main() -> None:  # pragma: no cover - console entry for the stand-alone app
    app()

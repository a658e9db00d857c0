"""Pictures and files of a painting run: canvas.png, drawing.gif, joint_setpoints.csv.

Rendering uses Pillow directly (a dependency of matplotlib, so always present): a canvas
picture at ``px_per_mm`` with the desired strokes, the ink and a scale bar in mm, and an
animation of the arm drawing.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from neuroarm.errors import ConfigError
from neuroarm.painting.plan import FeasibilityError, first_violation

DESIRED = (150, 180, 230)
INK = (20, 20, 60)
SPURIOUS = (210, 40, 40)
GRID = (200, 200, 200)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def render_canvas(path, canvas, strokes, drawn_segments, *, px_per_mm: float = 8.0, title: str = "",
                  lines: tuple[str, ...] = ()) -> None:
    """Write the drawn ink over the desired strokes, with a 10 mm scale bar.

    Parameters
    ----------
    path : path of the PNG file
    canvas : Canvas
    strokes : list of (N, 2) desired strokes, canvas mm
    drawn_segments : list of (N, 2) pen-down pieces of the drawn trace, canvas mm
    px_per_mm : resolution
    title, lines : text above the canvas
    """
    from PIL import Image, ImageDraw

    ss = 2  # supersampling for smooth lines
    k = px_per_mm * ss
    pad = int(12 * k / ss) * ss
    head = (24 + 18 * len(lines)) * ss
    W = int(round(canvas.width * k)) + 2 * pad
    H = int(round(canvas.height * k)) + 2 * pad + head
    im = Image.new("RGB", (W, H), "white")
    dr = ImageDraw.Draw(im)

    def xy(p):
        p = np.asarray(p, float)
        return [(pad + x * k, head + pad + (canvas.height - y) * k) for x, y in p]

    dr.rectangle([pad, head + pad, pad + canvas.width * k, head + pad + canvas.height * k], outline=GRID,
                 width=ss)
    for s in strokes:
        dr.line(xy(s), fill=DESIRED, width=max(1, int(round(1.0 * k))), joint="curve")
    for s in drawn_segments:
        if len(s) >= 2:
            dr.line(xy(s), fill=INK, width=max(1, int(round(0.3 * k))), joint="curve")
    # scale bar: 10 mm at the lower left, below the canvas
    x0, y0 = pad, head + pad + canvas.height * k + pad * 0.5
    dr.line([(x0, y0), (x0 + 10 * k, y0)], fill="black", width=2 * ss)
    for xe in (x0, x0 + 10 * k):
        dr.line([(xe, y0 - 3 * ss), (xe, y0 + 3 * ss)], fill="black", width=ss)
    font = _font(12 * ss)
    dr.text((x0 + 10 * k + 6 * ss, y0 - 7 * ss), "10 mm", fill="black", font=font)
    dr.text((pad, 4 * ss), title, fill="black", font=_font(14 * ss))
    for i, line in enumerate(lines):
        dr.text((pad, (24 + 18 * i) * ss), line, fill=(60, 60, 60), font=font)
    im = im.resize((W // ss, H // ss), Image.LANCZOS)
    im.save(path, format="PNG", optimize=False)


def render_animation(path, canvas, arm, strokes, t, q, pen, *, fps: float = 10.0, px_per_mm: float = 2.0,
                     speedup: float = 1.0) -> int:
    """Write an animated GIF of the arm drawing; returns the number of frames.

    Parameters
    ----------
    t : (N,) s; q : (N, 2) rad, the simulated joint angles; pen : (N,) bool pen state.
    """
    from PIL import Image, ImageDraw

    from neuroarm.kinematics.two_link import elbow_position, forward_kinematics

    tip = canvas.from_base_m(forward_kinematics(arm.l1, arm.l2, q))
    elbow = canvas.from_base_m(elbow_position(arm.l1, q))
    base = canvas.from_base_m(np.zeros(2))
    allx = np.concatenate([tip[:, 0], elbow[:, 0], [base[0], 0, canvas.width]])
    ally = np.concatenate([tip[:, 1], elbow[:, 1], [base[1], 0, canvas.height]])
    lo = np.array([allx.min(), ally.min()]) - 10
    hi = np.array([allx.max(), ally.max()]) + 10
    W, H = (int(math.ceil((hi - lo)[0] * px_per_mm)), int(math.ceil((hi - lo)[1] * px_per_mm)))

    def xy(p):
        p = np.atleast_2d(p)
        return [((x - lo[0]) * px_per_mm, (hi[1] - y) * px_per_mm) for x, y in p]

    paper = Image.new("RGB", (W, H), "white")
    pd = ImageDraw.Draw(paper)
    (x0, y0), (x1, y1) = xy([[0, canvas.height], [canvas.width, 0]])
    pd.rectangle([x0, y0, x1, y1], outline=GRID)
    for s in strokes:
        pd.line(xy(s), fill=DESIRED, width=1)
    step = max(1, int(round(1.0 / fps * speedup / max(np.median(np.diff(t)), 1e-9))))
    frames = []
    last = 0
    idx = list(range(0, len(t), step))
    if idx[-1] != len(t) - 1:
        idx.append(len(t) - 1)
    for i in idx:
        seg = slice(last, i + 1)
        pts, pn = tip[seg], pen[seg]
        for j in range(len(pts) - 1):
            if pn[j] and pn[j + 1]:
                pd.line(xy(pts[j:j + 2]), fill=INK, width=1)
        last = i
        fr = paper.copy()
        d = ImageDraw.Draw(fr)
        d.line(xy(np.stack([base, elbow[i], tip[i]])), fill=(90, 90, 90), width=3)
        for p, r in ((base, 4), (elbow[i], 3)):
            (cx, cy), = xy(p)
            d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(90, 90, 90))
        (cx, cy), = xy(tip[i])
        d.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], fill=INK if pen[i] else "white", outline=INK)
        d.text((4, 4), f"t = {t[i]:5.1f} s", fill="black")
        frames.append(fr.convert("P", palette=Image.ADAPTIVE, colors=32))
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:],
                   duration=int(round(1000 / fps)), loop=0)
    return len(frames)


@dataclass(frozen=True)
class ServoCalibration:
    """Joint angle -> servo pulse width, linear.

    ``servo angle = q - offset``; the servo maps ``[angle_min, angle_max]`` deg linearly to
    ``[pulse_min, pulse_max]`` us.  Defaults: MG996R, 500-2500 us over -90..+90 deg, mounted
    with its centre at q = 90 deg on both joints (the home pose; the spec's hardware window
    q in [0, 180] deg of section 2.4), which holds the whole canvas.
    """

    pulse_min_us: float = 500.0
    pulse_max_us: float = 2500.0
    angle_min_deg: float = -90.0
    angle_max_deg: float = 90.0
    offset_deg: tuple[float, float] = (90.0, 90.0)

    def __post_init__(self):
        if not self.angle_max_deg > self.angle_min_deg:
            raise ConfigError(f"servo calibration: angle_max_deg must exceed angle_min_deg; got "
                              f"{self.angle_min_deg}..{self.angle_max_deg}")
        if self.pulse_max_us == self.pulse_min_us:
            raise ConfigError("servo calibration: pulse_min_us and pulse_max_us must differ")
        if len(self.offset_deg) != 2:
            raise ConfigError(f"servo calibration: offset_deg needs one value per joint; got {self.offset_deg}")

    def pulses(self, q_deg: np.ndarray) -> np.ndarray:
        """Pulse widths (N, 2) us for joint angles (N, 2) deg."""
        a = np.asarray(q_deg, float) - np.asarray(self.offset_deg, float)
        u = (a - self.angle_min_deg) / (self.angle_max_deg - self.angle_min_deg)
        return self.pulse_min_us + u * (self.pulse_max_us - self.pulse_min_us)

    def check(self, q_deg: np.ndarray, t: np.ndarray) -> None:
        """Raise :class:`FeasibilityError` where a setpoint leaves the servo's calibrated travel."""
        a = np.asarray(q_deg, float) - np.asarray(self.offset_deg, float)
        hit = first_violation((a < self.angle_min_deg - 1e-9) | (a > self.angle_max_deg + 1e-9))
        if hit:
            j, i = hit
            raise FeasibilityError(
                f"t = {t[i]:.3f} s: q{j + 1} = {q_deg[i, j]:.1f} deg is servo angle {a[i, j]:.1f} deg, outside "
                f"the calibrated travel {self.angle_min_deg:g}..{self.angle_max_deg:g} deg (offset "
                f"{self.offset_deg[j]:g} deg); change the servo offset")


def write_setpoints(path, t: np.ndarray, q: np.ndarray, pen: np.ndarray, calibration: ServoCalibration) -> None:
    """Joint references at the given instants: degrees, pulse widths and the pen state.

    Columns: t_s, q1_deg, q2_deg, servo1_us, servo2_us, pen_down (0/1).
    """
    qdeg = np.degrees(q)
    us = calibration.pulses(qdeg)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "q1_deg", "q2_deg", "servo1_us", "servo2_us", "pen_down"])
        for i in range(len(t)):
            w.writerow([f"{t[i]:.3f}", f"{qdeg[i, 0]:.4f}", f"{qdeg[i, 1]:.4f}", f"{us[i, 0]:.1f}",
                        f"{us[i, 1]:.1f}", int(pen[i])])

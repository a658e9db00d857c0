"""Input pipeline (K27) and the SVG / picture readers of the ``paint`` extra; skipped cleanly
when svgelements or Pillow is absent."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from neuroarm.painting import Canvas, DrawingError, prepare_drawing
from neuroarm.painting.inputs import read_input
from neuroarm.painting.judge import hausdorff_polylines

CANVAS = Canvas()
HOME_MM = np.array([-60.0, 10.0])


def _prepared(path, fit=True):
    d = read_input(path)
    return prepare_drawing(d, CANVAS, fit=fit or d.info.get("needs_fit", False), home_mm=HOME_MM)


def _transformed(pr, curves):
    s, off = pr.info["fit_scale"], np.asarray(pr.info.get("fit_offset_mm", (0.0, 0.0)))
    return [c * s + off for c in curves]


def test_k27_polyline_json(tmp_path):
    th = np.linspace(0, 2 * np.pi, 721)
    circle = np.stack([50 + 30 * np.cos(th), 40 + 30 * np.sin(th)], 1)
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"units": "mm", "strokes": [circle.tolist(), [[0, 0], [100, 0]]]}))
    pr = _prepared(p)
    assert len(pr.strokes) == 2
    assert hausdorff_polylines(pr.strokes, _transformed(pr, [circle, np.array([[0.0, 0], [100, 0]])])) < 0.3


def _bezier(p0, p1, p2, p3, n=4001):
    u = np.linspace(0, 1, n)[:, None]
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u ** 2 * p2 + u ** 3 * p3


def test_k27_svg_cubic_bezier_and_line(tmp_path):
    pytest.importorskip("svgelements")
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="200" height="100" viewBox="0 0 200 100">'
           '<path d="M 10 90 C 40 -20, 120 140, 190 20" fill="none" stroke="black"/>'
           '<line x1="10" y1="10" x2="190" y2="60" stroke="black"/></svg>')
    p = tmp_path / "b.svg"
    p.write_text(svg)
    pr = _prepared(p)
    assert len(pr.strokes) == 2
    mm = 25.4 / 96  # SVG user units (px) to mm; y flipped about the 100 px height
    pts = [np.array(q, float) for q in ([10, 90], [40, -20], [120, 140], [190, 20])]
    bez = _bezier(*pts)
    line = np.array([[10.0, 10], [190, 60]])
    exact = [np.column_stack([c[:, 0], 100 - c[:, 1]]) * mm for c in (bez, line)]
    assert hausdorff_polylines(pr.strokes, _transformed(pr, exact)) < 0.3


def test_svg_shapes_transforms_and_units(tmp_path):
    pytest.importorskip("svgelements")
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="120mm" height="80mm" viewBox="0 0 120 80">'
           '<g transform="translate(60 40)"><circle cx="0" cy="0" r="20" fill="none" stroke="black"/></g>'
           '<rect x="10" y="10" width="20" height="10" transform="rotate(0)"/>'
           '<polyline points="100,70 110,70 110,60" fill="none" stroke="black"/></svg>')
    p = tmp_path / "s.svg"
    p.write_text(svg)
    d = read_input(p)
    assert len(d.strokes) == 3
    circ = min(d.strokes, key=lambda s: np.abs(np.linalg.norm(s - [60, 40], axis=1) - 20).max())
    r = np.linalg.norm(circ - [60, 40], axis=1)
    # canvas mm, y up about the 80 mm height (svgelements draws circles as arcs; 5e-5 mm from exact)
    assert np.abs(r - 20).max() < 1e-3 and len(circ) > 20
    rect = [s for s in d.strokes if len(s) == 5][0]
    assert np.allclose(np.sort(np.unique(rect[:, 1])), [60, 70])  # SVG y 10..20 -> canvas y 70..60
    pr = prepare_drawing(d, CANVAS, fit=False, home_mm=HOME_MM)
    assert len(pr.strokes) == 3


def test_svg_without_drawable_element(tmp_path):
    pytest.importorskip("svgelements")
    p = tmp_path / "t.svg"
    p.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"><text x="1" y="5">hi</text></svg>')
    with pytest.raises(DrawingError, match="no drawable element"):
        read_input(p)
    q = tmp_path / "broken.svg"
    q.write_text("<svg <<<")
    with pytest.raises(DrawingError, match="broken.svg"):
        read_input(q)


def _disc_png(path, size=400, radius=150):
    from PIL import Image

    r, c = np.mgrid[0:size, 0:size]
    ink = (c - (size - 1) / 2) ** 2 + (r - (size - 1) / 2) ** 2 <= radius ** 2
    Image.fromarray(np.where(ink, 0, 255).astype(np.uint8)).save(path)


def test_k27_picture_disc_outline(tmp_path):
    pytest.importorskip("PIL")
    p = tmp_path / "disc.png"
    _disc_png(p)
    pr = _prepared(p)
    assert len(pr.strokes) == 1
    th = np.linspace(0, 2 * np.pi, 20001)
    exact = np.stack([199.5 + 150 * np.cos(th), 199.5 + 150 * np.sin(th)], 1)  # pixel centres, y up
    assert hausdorff_polylines(pr.strokes, _transformed(pr, [exact])) < 0.3


def test_picture_centerline_of_a_thick_line(tmp_path):
    pytest.importorskip("PIL")
    from PIL import Image, ImageDraw

    im = Image.new("L", (300, 200), 255)
    ImageDraw.Draw(im).line([(30, 100), (270, 100)], fill=0, width=15)
    p = tmp_path / "line.jpg"
    im.save(p, quality=95)
    d = read_input(p, picture_mode="centerline")
    longest = max(d.strokes, key=len)
    assert np.ptp(longest[:, 0]) > 200 and np.abs(longest[:, 1] - (199 - 100)).max() <= 2.0


def test_picture_without_strokes(tmp_path):
    pytest.importorskip("PIL")
    from PIL import Image

    p = tmp_path / "blank.png"
    Image.new("RGB", (64, 64), "white").save(p)
    with pytest.raises(DrawingError, match="the picture has no strokes"):
        read_input(p)
    q = tmp_path / "fake.png"
    q.write_bytes(b"not a png")
    with pytest.raises(DrawingError, match="not a readable picture"):
        read_input(q)


def test_unknown_input_type(tmp_path):
    p = tmp_path / "drawing.dxf"
    p.write_text("0\nSECTION\n")
    with pytest.raises(DrawingError, match="unknown input type '.dxf'"):
        read_input(p)

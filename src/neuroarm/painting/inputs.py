"""Readers that turn an input file into strokes: polyline JSON, SVG, raster pictures.

* ``.json``: the polyline format of :mod:`neuroarm.painting.strokes` (canvas mm).
* ``.svg``: every shape (paths with lines, quadratic and cubic Beziers and arcs, lines,
  polylines, polygons, rectangles, circles, ellipses), with its transforms, sampled to a chord
  tolerance; each subpath is a stroke; SVG user units are converted to mm (96 per inch) and
  ``y`` is flipped (SVG ``y`` points down).  Needs the ``paint`` extra (svgelements).
* ``.png``, ``.jpg``, ``.jpeg``: grey levels, an Otsu threshold (dark is ink), then either
  the outlines of the ink (marching squares at level 0.5) or its centre lines (Zhang-Suen
  thinning, then chains of skeleton pixels).  Needs Pillow.  Pixels have no physical size, so
  pictures are always fitted to the canvas.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neuroarm.painting.strokes import Drawing, DrawingError, read_polyline_json

SVG_SUFFIXES = (".svg",)
PICTURE_SUFFIXES = (".png", ".jpg", ".jpeg")
MM_PER_PX = 25.4 / 96.0


def read_input(path, *, picture_mode: str = "outline", chord_tol_mm: float = 0.1,
               threshold: float | None = None) -> Drawing:
    """Read any supported input into a :class:`Drawing` in canvas mm (pictures in pixels,
    flagged ``info["needs_fit"]``).

    Raises
    ------
    DrawingError
        For a missing file, an unknown suffix, malformed content or nothing drawable.
    """
    path = Path(path)
    if not path.is_file():
        raise DrawingError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".json":
        return read_polyline_json(path)
    if suffix in SVG_SUFFIXES:
        return read_svg(path, chord_tol_mm=chord_tol_mm)
    if suffix in PICTURE_SUFFIXES:
        return read_picture(path, mode=picture_mode, threshold=threshold)
    raise DrawingError(f"{path.name}: unknown input type {suffix!r}; give a polyline .json, an .svg, "
                       f"or a .png/.jpg picture")


# --------------------------------------------------------------------------- SVG
def _optional(module: str):
    try:
        return __import__(module)
    except ImportError:
        raise DrawingError(f"reading this input needs the optional package {module!r}: "
                           f"pip install 'neuroarm[paint]'") from None


def _sample_curve(point, tol: float, max_depth: int = 14) -> list[np.ndarray]:
    """Points of a parametric curve ``point(u)``, u in [0, 1], whose chords stay within ``tol``
    of the curve (checked at the quarter points of every piece); excludes u = 0."""
    out = []
    stack = [(0.0, 1.0, point(0.0), point(1.0), 0)]
    while stack:
        u0, u1, p0, p1, depth = stack.pop()
        um = 0.5 * (u0 + u1)
        pm = point(um)
        chord = p1 - p0
        L = float(np.hypot(*chord))

        def dev(p):
            if L < 1e-15:
                return float(np.hypot(*(p - p0)))
            return abs(float(chord[0] * (p[1] - p0[1]) - chord[1] * (p[0] - p0[0]))) / L

        worst = max(dev(pm), dev(point(0.5 * (u0 + um))), dev(point(0.5 * (um + u1))))
        if worst > tol and depth < max_depth:
            stack.append((um, u1, pm, p1, depth + 1))  # processed after the first half
            stack.append((u0, um, p0, pm, depth + 1))
        else:
            out.append(p1)
    return out


def read_svg(path, *, chord_tol_mm: float = 0.1) -> Drawing:
    """Strokes of every drawable SVG element (canvas mm, y up); see the module docstring."""
    _optional("svgelements")
    import svgelements as se

    path = Path(path)
    try:
        svg = se.SVG.parse(str(path), reify=True, ppi=96.0)
    except Exception as err:  # svgelements raises plain parser errors of several kinds
        raise DrawingError(f"{path.name}: not a readable SVG file ({type(err).__name__}: {err})") from None
    height_px = None
    try:
        if svg.height is not None and float(svg.height) > 0:
            height_px = float(svg.height)
    except (TypeError, ValueError):
        height_px = None
    tol_px = chord_tol_mm / MM_PER_PX
    strokes_px: list[np.ndarray] = []
    for el in svg.elements():
        if not isinstance(el, se.Shape) or isinstance(el, se.SVG):
            continue
        if el.values.get("display") == "none" or el.values.get("visibility") == "hidden":
            continue
        try:
            p = se.Path(el)
        except Exception:
            continue
        current: list[np.ndarray] = []
        start = None
        for seg in p:
            if isinstance(seg, se.Move):
                if len(current) >= 2:
                    strokes_px.append(np.array(current))
                start = np.array([seg.end.x, seg.end.y], float)
                current = [start]
                continue
            if seg.start is None or seg.end is None:
                continue
            if not current:
                start = np.array([seg.start.x, seg.start.y], float)
                current = [start]
            if isinstance(seg, se.Close):
                current.append(start.copy())
                if len(current) >= 2:
                    strokes_px.append(np.array(current))
                current = [start.copy()]
            elif isinstance(seg, se.Line):
                current.append(np.array([seg.end.x, seg.end.y], float))
            else:
                def pt(u, seg=seg):
                    q = seg.point(u)
                    return np.array([q.x, q.y], float)

                current.extend(_sample_curve(pt, tol_px))
        if len(current) >= 2:
            strokes_px.append(np.array(current))
    strokes_px = [s for s in strokes_px if len(s) >= 2 and np.all(np.isfinite(s))
                  and float(np.linalg.norm(np.diff(s, axis=0), axis=1).sum()) > 0]
    if not strokes_px:
        raise DrawingError(f"{path.name}: the SVG has no drawable element (path, line, polyline, polygon, "
                           f"rect, circle or ellipse)")
    if height_px is None:
        height_px = max(float(s[:, 1].max()) for s in strokes_px)
    strokes = [np.column_stack([s[:, 0], height_px - s[:, 1]]) * MM_PER_PX for s in strokes_px]
    return Drawing(strokes, source=path.name, info={"input": "svg"})


# --------------------------------------------------------------------------- pictures
def otsu_threshold(grey: np.ndarray) -> float:
    """Otsu's threshold of 8-bit grey levels (maximises the between-class variance)."""
    hist = np.bincount(np.clip(grey, 0, 255).astype(np.int64).ravel(), minlength=256).astype(float)
    w = hist.cumsum()
    mu = (hist * np.arange(256)).cumsum()
    total, mu_t = w[-1], mu[-1]
    w0 = w
    w1 = total - w
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (mu_t * w0 - total * mu) ** 2 / (w0 * w1)
    between[~np.isfinite(between)] = -1
    return float(np.argmax(between)) + 0.5


def _load_grey(path: Path) -> np.ndarray:
    _optional("PIL")
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info:
                im = im.convert("RGBA")
                bg = Image.new("RGBA", im.size, (255, 255, 255, 255))
                im = Image.alpha_composite(bg, im)
            grey = np.asarray(im.convert("L"), dtype=float)
    except (UnidentifiedImageError, OSError, ValueError) as err:
        raise DrawingError(f"{path.name}: not a readable picture ({err})") from None
    return grey


def ink_mask(grey: np.ndarray, threshold: float | None = None) -> np.ndarray:
    """Boolean ink mask: pixels darker than the threshold (Otsu when None)."""
    if grey.max() - grey.min() < 1e-9:
        return np.zeros(grey.shape, dtype=bool)
    thr = otsu_threshold(grey) if threshold is None else float(threshold)
    return grey < thr


# marching squares: for each cell case (bit 0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left)
# the pairs of cell edges joined (edges: 0 top, 1 right, 2 bottom, 3 left)
_CASES = {1: [(3, 0)], 2: [(0, 1)], 3: [(3, 1)], 4: [(1, 2)], 5: [(3, 0), (1, 2)], 6: [(0, 2)],
          7: [(3, 2)], 8: [(2, 3)], 9: [(2, 0)], 10: [(0, 1), (2, 3)], 11: [(2, 1)], 12: [(1, 3)],
          13: [(1, 0)], 14: [(0, 3)]}


def contours(mask: np.ndarray) -> list[np.ndarray]:
    """Closed outlines of a binary mask at level 0.5, (N, 2) arrays of (col, row) pixel centres.

    The mask is padded with background so every outline closes.
    """
    m = np.pad(mask.astype(np.uint8), 1)
    tl, tr, br, bl = m[:-1, :-1], m[:-1, 1:], m[1:, 1:], m[1:, :-1]
    case = tl | (tr << 1) | (br << 2) | (bl << 3)
    rows, cols = np.nonzero((case > 0) & (case < 15))

    # edge midpoint keys: horizontal edges ('h', r, c) between (r, c) and (r, c+1), vertical ('v', r, c)
    def edge_key(r, c, e):
        if e == 0:
            return (0, r, c)
        if e == 2:
            return (0, r + 1, c)
        if e == 3:
            return (1, r, c)
        return (1, r, c + 1)

    nxt: dict = {}
    for r, c in zip(rows.tolist(), cols.tolist()):
        for a, b in _CASES[int(case[r, c])]:
            nxt[edge_key(r, c, a)] = edge_key(r, c, b)
    out = []
    while nxt:
        k0, k = nxt.popitem()
        chain = [k0, k]
        while k in nxt:
            k = nxt.pop(k)
            chain.append(k)
        pts = np.array([(c + 0.5, r) if kind == 0 else (c, r + 0.5) for kind, r, c in chain], float)
        out.append(pts - 1.0)  # undo the padding: coordinates of pixel centres
    return out


def zhang_suen(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a binary mask to a one-pixel-wide skeleton."""
    img = np.pad(mask.astype(np.uint8), 1)
    while True:
        changed = False
        for step in (0, 1):
            P = img
            p2, p3, p4 = P[:-2, 1:-1], P[:-2, 2:], P[1:-1, 2:]
            p5, p6, p7 = P[2:, 2:], P[2:, 1:-1], P[2:, :-2]
            p8, p9 = P[1:-1, :-2], P[:-2, :-2]
            nb = [p2, p3, p4, p5, p6, p7, p8, p9]
            B = sum(n.astype(np.int16) for n in nb)
            A = sum(((nb[i] == 0) & (nb[(i + 1) % 8] == 1)).astype(np.int16) for i in range(8))
            if step == 0:
                c1 = (p2 * p4 * p6) == 0
                c2 = (p4 * p6 * p8) == 0
            else:
                c1 = (p2 * p4 * p8) == 0
                c2 = (p2 * p6 * p8) == 0
            rm = (P[1:-1, 1:-1] == 1) & (B >= 2) & (B <= 6) & (A == 1) & c1 & c2
            if rm.any():
                img[1:-1, 1:-1][rm] = 0
                changed = True
        if not changed:
            break
    return img[1:-1, 1:-1].astype(bool)


_NB = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def skeleton_chains(skel: np.ndarray) -> list[np.ndarray]:
    """Chains of 8-connected skeleton pixels between end points and junctions, plus loops,
    as (N, 2) arrays of (col, row)."""
    pix = set(zip(*np.nonzero(skel)))
    if not pix:
        return []

    def nbrs(p):
        return [(p[0] + dr, p[1] + dc) for dr, dc in _NB if (p[0] + dr, p[1] + dc) in pix]

    deg = {p: len(nbrs(p)) for p in pix}
    used_edges: set = set()
    chains = []

    def walk(a, b):
        chain = [a, b]
        used_edges.add(frozenset((a, b)))
        prev, cur = a, b
        while deg[cur] == 2:
            nxt = [n for n in nbrs(cur) if n != prev and frozenset((cur, n)) not in used_edges]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            used_edges.add(frozenset((prev, cur)))
            chain.append(cur)
        return chain

    for p in sorted(pix):
        if deg[p] != 2:
            for n in nbrs(p):
                if frozenset((p, n)) not in used_edges:
                    chains.append(walk(p, n))
    for p in sorted(pix):  # loops without end points or junctions
        for n in nbrs(p):
            if frozenset((p, n)) not in used_edges:
                chains.append(walk(p, n))
    return [np.array([(c, r) for r, c in ch], float) for ch in chains if len(ch) >= 2]


def picture_strokes(mask: np.ndarray, mode: str = "outline") -> list[np.ndarray]:
    """Strokes (col, row) of an ink mask: ``outline`` contours or ``centerline`` chains."""
    if mode == "outline":
        return contours(mask)
    if mode == "centerline":
        return skeleton_chains(zhang_suen(mask))
    raise DrawingError(f"picture mode must be 'outline' or 'centerline'; got {mode!r}")


def read_picture(path, *, mode: str = "outline", threshold: float | None = None) -> Drawing:
    """Strokes of a PNG or JPEG picture in pixel units with ``y`` up (fit them to the canvas)."""
    path = Path(path)
    grey = _load_grey(path)
    mask = ink_mask(grey, threshold)
    strokes = picture_strokes(mask, mode) if mask.any() else []
    strokes = [s for s in strokes if len(s) >= 2]
    if not strokes:
        raise DrawingError(f"{path.name}: the picture has no strokes (no pixel darker than the threshold"
                           f"{'' if mask.any() else ' or a uniform image'}); use a dark drawing on a light background")
    h = grey.shape[0]
    strokes = [np.column_stack([s[:, 0], (h - 1) - s[:, 1]]) for s in strokes]
    return Drawing(strokes, source=path.name, info={"input": "picture", "mode": mode, "needs_fit": True,
                                                    "pixels": list(grey.shape[::-1])})

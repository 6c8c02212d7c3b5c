"""Placing a picture's text labels where they overlap nothing: each label is tried at its candidate
places in turn (its usual place first) and kept at the first where its outline crosses no other
label, no drawn line, marker or patch and not the legend. Outlines are oriented boxes in display
coordinates (a label written along a link is a rotated box, not its axis-aligned extent), and the
test of two convex outlines is the separating-axis theorem.

`collisions(ax)` lists what still overlaps: the robot pictures' tests assert it is empty.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

PAD = 1.0  # pixels of clearance around a label


def _renderer(ax):
    return ax.figure.canvas.get_renderer()


def text_outline(text, renderer=None) -> np.ndarray:
    """The (4, 2) corners of a text's box in display coordinates, rotated with the text (rotation
    about its anchor, as `rotation_mode="anchor"` draws it; an unrotated text: its extent)."""
    renderer = renderer or _renderer(text.axes)
    angle = text.get_rotation()
    if angle % 360.0 == 0.0 or text.get_rotation_mode() != "anchor":
        box = text.get_window_extent(renderer)
        return np.array([[box.x0, box.y0], [box.x1, box.y0], [box.x1, box.y1], [box.x0, box.y1]])
    text.set_rotation(0.0)
    try:
        box = text.get_window_extent(renderer)
    finally:
        text.set_rotation(angle)
    anchor = text.get_transform().transform(text.get_position())
    corners = np.array([[box.x0, box.y0], [box.x1, box.y0], [box.x1, box.y1], [box.x0, box.y1]]) - anchor
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    return anchor + corners @ np.array([[c, s], [-s, c]])


def _grown(outline: np.ndarray, pad: float) -> np.ndarray:
    centre = outline.mean(axis=0)
    d = outline - centre
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return centre + d * (1.0 + pad / np.maximum(n, 1e-9))


def _axes_of(poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.column_stack([-edges[:, 1], edges[:, 0]])
    length = np.linalg.norm(normals, axis=1)
    return normals[length > 1e-12] / length[length > 1e-12, None]


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons (k, 2) overlap (a segment is a polygon of two points)."""
    for axis in np.concatenate([_axes_of(a), _axes_of(b)]):
        pa, pb = a @ axis, b @ axis
        if pa.max() < pb.min() or pb.max() < pa.min():
            return False
    return True


def obstacles(ax, skip: Iterable = ()) -> list[np.ndarray]:
    """The convex pieces a label must not cross, in display coordinates: every segment of every
    visible line, a box per marker, every patch's outline (its convex hull), the legend."""
    renderer = _renderer(ax)
    skip = set(map(id, skip))
    out: list[np.ndarray] = []
    for line in ax.get_lines():
        if not line.get_visible() or id(line) in skip:
            continue
        xy = line.get_transform().transform(line.get_xydata())
        if line.get_linestyle() not in ("None", "", " ") and len(xy) > 1:
            out += [xy[k:k + 2] for k in range(len(xy) - 1)]
        if line.get_marker() not in (None, "None", "", " "):
            r = 0.5 * line.get_markersize() * ax.figure.dpi / 72.0
            out += [p + r * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) for p in xy]
    for patch in ax.patches:
        if patch.get_visible() and id(patch) not in skip:
            out.append(_hull(patch.get_transform().transform(patch.get_path().vertices)))
    legend = ax.get_legend()
    if legend is not None:
        box = legend.get_window_extent(renderer)
        out.append(np.array([[box.x0, box.y0], [box.x1, box.y0], [box.x1, box.y1], [box.x0, box.y1]]))
    return out


def _turn(o, a, b) -> float:
    """z of (a - o) x (b - o): positive for a left turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of points (k, 2)."""
    pts = sorted(map(tuple, np.round(points, 6)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        chain: list = []
        for p in seq:
            while len(chain) >= 2 and _turn(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


class Shapes:
    """Convex outlines with their bounding boxes, so that a test against many (the trajectory's
    thousand segments) only runs the exact test on the few whose boxes meet."""

    def __init__(self, outlines: list[np.ndarray]) -> None:
        self.outlines = list(outlines)
        self.low = np.array([o.min(axis=0) for o in self.outlines]).reshape(-1, 2)
        self.high = np.array([o.max(axis=0) for o in self.outlines]).reshape(-1, 2)

    def add(self, outline: np.ndarray) -> None:
        self.outlines.append(outline)
        self.low = np.vstack([self.low, outline.min(axis=0)])
        self.high = np.vstack([self.high, outline.max(axis=0)])

    def meets(self, outline: np.ndarray) -> bool:
        low, high = outline.min(axis=0), outline.max(axis=0)
        near = np.flatnonzero(np.all((self.low <= high) & (self.high >= low), axis=1))
        return any(convex_overlap(outline, self.outlines[k]) for k in near)


def place(ax, make: Callable[[dict], object], candidates: list[dict], placed: list, avoid: "list[np.ndarray] | Shapes",
          strict: bool = True):
    """Draw a label at the first candidate (keywords for `make`, which draws and returns the text)
    whose outline lies within the axes and meets none of the `placed` labels' outlines and none of
    `avoid`; failing that (`strict` false), at the first that meets no placed label; failing that,
    at the first candidate. Appends the label to `placed` and returns it."""
    renderer = _renderer(ax)
    others = Shapes([_grown(text_outline(t, renderer), PAD) for t in placed])
    avoid = avoid if isinstance(avoid, Shapes) else Shapes(avoid)
    frame = ax.get_window_extent(renderer)

    def free(options: dict, keep_off_shapes: bool):
        text = make(options)
        outline = _grown(text_outline(text, renderer), PAD)
        inside = (outline[:, 0].min() >= frame.x0 and outline[:, 0].max() <= frame.x1
                  and outline[:, 1].min() >= frame.y0 and outline[:, 1].max() <= frame.y1)
        if inside and not others.meets(outline) and not (keep_off_shapes and avoid.meets(outline)):
            return text
        text.remove()
        return None

    for keep_off_shapes in ((True,) if strict else (True, False)):
        for options in candidates:
            text = free(options, keep_off_shapes)
            if text is not None:
                placed.append(text)
                return text
    text = make(candidates[0])
    placed.append(text)
    return text


def collisions(ax, labels: list, avoid: list[np.ndarray]) -> list[str]:
    """What overlaps among `labels` (texts) and between them and `avoid`: one line each."""
    renderer = _renderer(ax)
    outlines = [text_outline(t, renderer) for t in labels]
    shapes = Shapes(avoid)
    found = []
    for i, a in enumerate(outlines):
        for j in range(i + 1, len(outlines)):
            if convex_overlap(a, outlines[j]):
                found.append(f"{labels[i].get_text()!r} over {labels[j].get_text()!r}")
        if shapes.meets(a):
            found.append(f"{labels[i].get_text()!r} over a line or shape")
    return found

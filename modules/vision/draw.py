"""Annotated frames for contact sheets: detections, fitted walkway edges, states."""
from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from modules import discretize as dz
from modules.perception.measurement import Measurement

COLOURS = {"litter": (255, 255, 0), "obstacle": (0, 255, 255), "walkway": (255, 128, 0)}
"""Annotation colours (RGB) per routine: yellow, cyan, orange (bright: the text they write
sits on the dark strip above the image, boxes and lines on the image)."""
STRIP_RGB = (25, 25, 25)
"""Background of the text strip above an annotated image."""
LINE_PX = 12
"""Height of one text line in that strip."""


def state_text(name: str, m: Measurement) -> str:
    """One-line summary: value and discrete state, or "not seen"."""
    if not m.seen:
        return f"{name}: not seen"
    if name == "walkway":
        s = int(dz.walkway_state(m.value[0], m.value[1]))
        return f"walk off {m.value[0]:+.2f}m hd {np.rad2deg(m.value[1]):+.0f}d s{s}"
    s = int(dz.object_state(m.value[0], m.value[1]))
    return f"{name[:3]} {m.value[0]:.1f}m {np.rad2deg(m.value[1]):+.0f}d s{s}"


def annotate(rgb: np.ndarray, measurements: Mapping[str, Measurement], *,
             scale: int = 3) -> np.ndarray:
    """Upscaled copy of rgb with the measurements drawn, below a dark text strip:
    (text_strip_px(len(measurements)) + H*scale, W*scale, 3) uint8.

    Objects: bounding box and contact pixel; walkway: both fitted edges; one text line
    per routine (value and state index, in the routine's colour) in the strip, so that
    the labels stay readable over a light sky and cover none of the image.
    """
    if scale < 1:
        raise ValueError(f"scale={scale}: must be >= 1")
    img = cv2.resize(np.asarray(rgb), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    for k, (name, m) in enumerate(measurements.items()):
        col = COLOURS.get(name, (255, 255, 255))
        if m.seen and "bbox" in m.extras:
            x0, y0, x1, y1 = (int(round(t * scale)) for t in m.extras["bbox"])
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), col, 1)
            u, v = m.extras["pixel"]
            cv2.circle(img, (int(u * scale), int(v * scale)), 3, col, -1)
        if m.seen and "edge_lines_px" in m.extras:
            for line in m.extras["edge_lines_px"]:   # polylines (k, 2) per edge
                for q0, q1 in zip(line[:-1], line[1:]):
                    if np.isfinite(q0).all() and np.isfinite(q1).all():
                        p0, p1 = (tuple(int(round(c * scale)) for c in pt) for pt in (q0, q1))
                        cv2.line(img, p0, p1, col, 1, cv2.LINE_AA)
    strip = np.empty((text_strip_px(len(measurements)), img.shape[1], 3), np.uint8)
    strip[:] = STRIP_RGB
    for k, (name, m) in enumerate(measurements.items()):
        cv2.putText(strip, state_text(name, m), (3, 10 + LINE_PX * k), cv2.FONT_HERSHEY_SIMPLEX,
                    0.35, COLOURS.get(name, (255, 255, 255)), 1, cv2.LINE_AA)
    return np.vstack([strip, img])


def text_strip_px(n_lines: int) -> int:
    """Height (pixels) of annotate()'s text strip for ``n_lines`` routines."""
    return LINE_PX * n_lines + 3


def contact_sheet(tiles: list[np.ndarray], *, cols: int = 4) -> np.ndarray:
    """Tiles (each (h, w, 3) uint8, same shape) in a grid with cols columns, black padding."""
    if not tiles:
        raise ValueError("tiles=[]: need at least one image")
    if cols < 1:
        raise ValueError(f"cols={cols}: must be >= 1")
    shape = tiles[0].shape
    if any(t.shape != shape for t in tiles):
        raise ValueError(f"tile shapes {sorted({t.shape for t in tiles})}: must all be equal")
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * shape[0], cols * shape[1], 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * shape[0]:(r + 1) * shape[0], c * shape[1]:(c + 1) * shape[1]] = t
    return sheet


def scale_bar(img: np.ndarray, px_per_m: float, label: str = "") -> np.ndarray:
    """Copy of a top-down image with a metric scale bar (1, 2, 5 x 10^k m, about a sixth
    of the width) at the bottom left and ``label`` at the top left, in white on black."""
    if not px_per_m > 0:
        raise ValueError(f"px_per_m={px_per_m}: must be > 0")
    out = np.ascontiguousarray(img).copy()
    h, w = out.shape[:2]
    target_m = w / px_per_m / 6.0
    k = 10.0 ** np.floor(np.log10(target_m))
    metres = max(m * k for m in (1.0, 2.0, 5.0) if m * k <= target_m)
    length = int(round(metres * px_per_m))
    x0, y0 = 12, h - 14
    cv2.rectangle(out, (x0 - 4, y0 - 18), (x0 + length + 60, h - 4), (0, 0, 0), -1)
    cv2.rectangle(out, (x0, y0 - 3), (x0 + length, y0 + 3), (255, 255, 255), -1)
    for x in (x0, x0 + length):
        cv2.line(out, (x, y0 - 7), (x, y0 + 7), (255, 255, 255), 2)
    cv2.putText(out, f"{metres:g} m", (x0 + length + 6, y0 + 4), cv2.FONT_HERSHEY_SIMPLEX,
                0.45, (255, 255, 255), 1, cv2.LINE_AA)
    if label:
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        cv2.rectangle(out, (4, 4), (12 + tw, 12 + th), (0, 0, 0), -1)
        cv2.putText(out, label, (8, 8 + th), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255),
                    1, cv2.LINE_AA)
    return out

"""Pictures of a model: the mean face and +-2 standard deviations of the first combined modes."""

from __future__ import annotations

import os

import cv2
import numpy as np

from vsynth.aam.model import AAM
from vsynth.media import write_png


def render_instance(model: AAM, c: np.ndarray, scale: int = 3, pad: int = 6, draw_points: bool = True) -> np.ndarray:
    """The model instance of AAM vector ``c`` in the reference frame, as a BGR uint8 tile."""
    p, b_a = model.decode(c)
    shape = model.shape_from_params(p, np.zeros(4)) + pad
    tex = model.texture_from_params(b_a)
    w = model.warp
    h, wd = w.height + 2 * pad, w.width + 2 * pad
    canvas, cover = w.warp_to_image(tex.reshape(w.num_pixels, model.channels), model.vertices(shape), (h, wd))
    if canvas.ndim == 2:
        canvas = cv2.cvtColor(canvas, cv2.COLOR_GRAY2BGR)
    canvas = canvas * cover[..., None] + 40 * (1 - cover[..., None])
    tile = cv2.resize(np.clip(canvas, 0, 255).astype(np.uint8), (wd * scale, h * scale), interpolation=cv2.INTER_CUBIC)
    if draw_points:
        for x, y in shape * scale:
            cv2.circle(tile, (int(round(x)), int(round(y))), 2, (0, 255, 0), -1, cv2.LINE_AA)
    return tile


def write_montage(model: AAM, png: str | os.PathLike, num_modes: int = 3) -> None:
    """Rows: the first combined modes; columns: -2 sd, mean, +2 sd."""

    rows = []
    for i in range(min(num_modes, model.dim)):
        tiles = []
        for k in (-2.0, 0.0, 2.0):
            c = np.zeros(model.dim)
            c[i] = k * np.sqrt(model.combined_eigenvalues[i])
            t = render_instance(model, c)
            cv2.putText(
                t, f"mode {i + 1} {k:+.0f} sd", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
            )
            tiles.append(t)
        rows.append(np.hstack(tiles))
    write_png(png, np.vstack(rows))

"""The speaker's background for rendering without the utterance's video (stage 2).

Among the annotated training frames, the one whose face is most neutral is kept: the shape nearest
the mean (the Mahalanobis norm of its shape parameters) with the lips closed (the inner-lip opening
over the mouth width), so that a synthesised mouth painted over it leaves no trace of the frame's
own. Stored with the model: ``background.png`` (the frame), ``background.json`` (utterance, frame,
its 34-point shape and pose, the video's frame rate, and the inter-ocular distance in pixels measured by dlib on the
annotated frames where it finds a face, which normalises landmark errors across speakers).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from vsynth.aam.detect import inter_ocular, landmarks68
from vsynth.aam.model import AAM
from vsynth.aam.render import Renderer
from vsynth.media import write_png
from vsynth.utils.fileio import atomic_write


def neutral_score(model: AAM, shape: np.ndarray) -> float:
    p, _ = model.params_from_shape(shape)
    mahalanobis = float(np.sqrt((p**2 / model.shape_eigenvalues).sum() / len(p)))
    inner = shape[12:20]
    width = np.linalg.norm(shape[0] - shape[6])
    opening = (inner[:, 1].max() - inner[:, 1].min()) / max(width, 1e-6)
    return mahalanobis + 4.0 * float(opening)


def choose_background(model: AAM, frames: list[tuple[str, int]], shapes: list[np.ndarray]) -> int:
    """Index of the most neutral of the annotated frames."""
    scores = [neutral_score(model, s) for s in shapes]
    return int(np.argmin(scores))


def write_background(
    model_dir: str | os.PathLike,
    model: AAM,
    frames: list[tuple[str, int]],
    images: list[np.ndarray],
    shapes: list[np.ndarray],
    frame_rate: float,
    max_iod_frames: int = 20,
) -> dict:


    k = choose_background(model, frames, shapes)
    _, pose = model.params_from_shape(shapes[k])
    iods = []
    for i in np.linspace(0, len(images) - 1, min(max_iod_frames, len(images))).astype(int):
        try:
            pts = landmarks68(images[i])
        except Exception:  # noqa: BLE001 - no detector for this face: no inter-ocular distance
            pts = None
        if pts is not None:
            iods.append(inter_ocular(pts))
    info = {
        "utt": frames[k][0],
        "frame": int(frames[k][1]),
        "pose": [float(v) for v in pose],
        "shape": [[float(x), float(y)] for x, y in shapes[k]],
        "frame_rate": float(frame_rate),
        "height": int(images[k].shape[0]),
        "width": int(images[k].shape[1]),
        "neutral_score": neutral_score(model, shapes[k]),
        "inter_ocular_px": float(np.median(iods)) if iods else None,
        "inter_ocular_frames": len(iods),
    }
    out = Path(model_dir)
    write_png(out / "background.png", images[k])
    with atomic_write(out / "background.json") as f:
        json.dump(info, f, indent=2)
        f.write("\n")
    return info


def background_renderer(model: AAM, background: np.ndarray, info: dict):
    """The renderer every system shares: colour-matched to the background frame."""

    return Renderer(model, reference=(background, np.asarray(info["shape"], float)))


def render_stream(renderer, mat: np.ndarray, background: np.ndarray, info: dict, feats_rate: float,
                  fps: float | None = None) -> list[np.ndarray]:
    """Frames at ``fps`` (default: the background video's frame rate) of an AAM stream at
    ``feats_rate``, painted over the background at its pose: the stream brought to the frames'
    centres by the inverse of the tracking's upsampling (cubic spline). Every render of a synthesis
    goes through here (stage 9's videos, ``local/animate.sh``, :mod:`vsynth.api`)."""
    from vsynth.aam.track import downsample

    rate = fps or info["frame_rate"]
    n = max(1, int(round(len(mat) / feats_rate * rate)))
    c = downsample(mat, feats_rate, rate, n) if len(mat) > 1 else np.repeat(mat, n, 0)
    return renderer.paint_frames(c, np.asarray(info["pose"], float), background)


def load_background(model_dir: str | os.PathLike) -> tuple[np.ndarray, dict]:
    import cv2

    d = Path(model_dir)
    png, js = d / "background.png", d / "background.json"
    if not png.is_file() or not js.is_file():
        raise FileNotFoundError(f"{d}: no speaker background (background.png, background.json; stage 2 writes them)")
    image = cv2.imread(str(png), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"{png}: not a readable image")
    try:
        info = json.loads(js.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{js}: not valid JSON ({e})") from None
    check_background_info(info, js, image.shape)
    return image, info


POSE_DIM = 4  # the similarity pose (a, b, tx, ty) of shape_from_params


def check_background_info(info, where, image_shape) -> None:
    """The stream contract of background.json: a pose of POSE_DIM finite numbers, a positive frame
    rate and the size of the background image."""
    if not isinstance(info, dict):
        raise ValueError(f"{where}: expected a JSON object")
    pose = info.get("pose")
    if (
        not isinstance(pose, list)
        or len(pose) != POSE_DIM
        or not all(isinstance(v, (int, float)) and np.isfinite(v) for v in pose)
    ):
        raise ValueError(f"{where}: 'pose' must be {POSE_DIM} finite numbers (a, b, tx, ty), got {pose!r}")
    rate = info.get("frame_rate")
    if not isinstance(rate, (int, float)) or not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"{where}: 'frame_rate' must be a positive number, got {rate!r}")
    if (info.get("height"), info.get("width")) != tuple(image_shape[:2]):
        raise ValueError(
            f"{where}: the background image is {image_shape[1]}x{image_shape[0]},"
            f" the JSON says {info.get('width')}x{info.get('height')}"
        )

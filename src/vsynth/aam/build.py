"""Stage 2, model building from the .pts annotations of training frames."""

from __future__ import annotations

import json
import os
from pathlib import Path

from vsynth.aam.background import write_background
from vsynth.aam.bootstrap import annotations_by_utt, existing_annotations, pts_path
from vsynth.aam.config import AamConfig
from vsynth.aam.model import AAM, build_aam
from vsynth.aam.montage import write_montage
from vsynth.landmarks import read_pts
from vsynth.media import read_video, video_frame_rate
from vsynth.utils.fileio import atomic_write


def build_from_annotations(
    videos: dict[str, str], landmark_dir: str | os.PathLike, config: AamConfig, model_dir: str | os.PathLike
) -> AAM:
    """Build and save ``<model_dir>/aam.npz``, ``aam.json`` (dimensions, variance kept, frames used)
    and ``montage.png``."""

    landmark_dir, model_dir = Path(landmark_dir), Path(model_dir)
    frames = existing_annotations(landmark_dir, set(videos))
    if len(frames) < 3:
        raise ValueError(f"{landmark_dir}: only {len(frames)} annotated training frames; run the bootstrap first")
    images, shapes, used = [], [], []
    for utt, ks in annotations_by_utt(landmark_dir, set(videos)).items():
        decoded = read_video(videos[utt])
        for k in ks:
            if k >= len(decoded):
                raise ValueError(
                    f"{pts_path(landmark_dir, utt, k)}: frame {k} is beyond the {len(decoded)} frames of {videos[utt]}"
                )
            images.append(decoded[k])
            shapes.append(read_pts(pts_path(landmark_dir, utt, k)))
            used.append((utt, k))
    model = build_aam(
        images,
        shapes,
        colour=config.colour,
        photometric=config.photometric,
        shape_variance=config.shape_variance,
        texture_variance=config.texture_variance,
        dim=config.dim,
        margin=config.margin,
    )
    model_dir.mkdir(parents=True, exist_ok=True)
    model.save(model_dir / "aam.npz")
    info = {
        "frames": len(shapes),
        "shape_modes": model.num_shape,
        "texture_modes": model.num_texture,
        "dim": model.dim,
        "channels": model.channels,
        "texture_pixels": model.warp.num_pixels,
        "variance_kept": model.variance_kept,
        "config": config.to_dict(),
    }
    with atomic_write(model_dir / "aam.json") as f:
        json.dump(info, f, indent=2, sort_keys=True)
        f.write("\n")
    write_montage(model, model_dir / "montage.png")
    write_background(model_dir, model, used, images, shapes, video_frame_rate(videos[used[0][0]]))
    return model


def build_background(videos: dict[str, str], landmark_dir: str | os.PathLike, model_dir: str | os.PathLike) -> dict:
    """The speaker background of an already built model (a model built before backgrounds existed)."""
    landmark_dir = Path(landmark_dir)
    model = AAM.load(Path(model_dir) / "aam.npz")
    frames = existing_annotations(landmark_dir, set(videos))
    images, shapes, used = [], [], []
    for utt, k in frames:
        decoded = read_video(videos[utt])
        if k < len(decoded):
            images.append(decoded[k])
            shapes.append(read_pts(pts_path(landmark_dir, utt, k)))
            used.append((utt, k))
    if not used:
        raise ValueError(f"{landmark_dir}: no annotated training frames")
    return write_background(model_dir, model, used, images, shapes, video_frame_rate(videos[used[0][0]]))

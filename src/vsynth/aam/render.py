"""Rendering AAM vectors back to video: AAM vector + global pose -> shape and texture -> warped
into a frame of the speaker and blended with a feathered mask; H.264 mp4 through PyAV, with audio
muxed when given, and a side-by-side mode (reference | synthesis) with captions."""

from __future__ import annotations

import os
from fractions import Fraction

import cv2
import numpy as np
from numba import njit

from vsynth.aam.model import AAM


@njit(cache=True, boundscheck=False)
def _blend(region, painted, mask):
    """region = uint8(clip(region * (1 - mask) + painted * mask + 0.5, 0, 255)) in place, in
    float32 as the numpy expression computes it, in one pass; a one-channel ``painted`` goes into
    every channel."""
    one, half = np.float32(1.0), np.float32(0.5)
    grey = painted.shape[2] == 1
    for y in range(region.shape[0]):
        for x in range(region.shape[1]):
            m = mask[y, x]
            keep = one - m
            for c in range(region.shape[2]):
                v = np.float32(region[y, x, c]) * keep + painted[y, x, 0 if grey else c] * m + half
                region[y, x, c] = np.uint8(min(max(v, np.float32(0.0)), np.float32(255.0)))


class Renderer:
    """Paints AAM vectors into frames. With a ``reference`` (a frame and its 34-point shape, e.g. the
    speaker background), the rendered texture gets the per-channel gain and offset that map the
    model's mean appearance onto that frame's (:func:`colour_correction`): the AAM vector gives
    the mouth's shape and appearance, the frame its lighting and colour."""

    def __init__(self, model: AAM, feather: float = 4.0, reference: tuple[np.ndarray, np.ndarray] | None = None):
        self.model = model
        self.feather = feather
        self.gain = np.ones(model.channels, np.float32)
        self.offset = np.zeros(model.channels, np.float32)
        if reference is not None:
            self.gain, self.offset = colour_correction(model, *reference)
        w = model.warp
        # Texture layout in the reference frame; outside the mesh, the mean texture extended outwards
        # (pixels there are only reached by bilinear interpolation at the mesh edge).
        self.base = w.texture_image(model.texture_mean.reshape(w.num_pixels, model.channels)).astype(np.float32)
        if self.base.ndim == 2:
            self.base = self.base[:, :, None]

    def paint(
        self, c: np.ndarray, pose: np.ndarray, background: np.ndarray, photometric: np.ndarray | None = None
    ) -> np.ndarray:
        """Render AAM vector ``c`` at ``pose`` over a BGR ``background`` frame, under a frame's own
        (C, 2) texture gain and bias where given (a tracked frame's lighting, which a model with
        photometric normalisation keeps out of ``c``), else the renderer's colour correction."""
        model, w = self.model, self.model.warp
        p, b_a = model.decode(np.asarray(c, float))
        shape = model.shape_from_params(p, np.asarray(pose, float))
        if photometric is not None:
            tex = model.texture_from_params(b_a, photometric).reshape(w.num_pixels, model.channels)
        else:
            tex = model.texture_from_params(b_a).reshape(w.num_pixels, model.channels) * self.gain + self.offset
        ref = self.base.copy()
        ref[w.pixel_rows, w.pixel_cols] = tex
        # Only the region around the mesh changes: the mesh's bounding box, widened by the reach of
        # the mask's erosion and blur (outside it the mask is zero and the frame is the background).
        verts = model.vertices(shape)
        k = int(2 * round(self.feather) + 1) if self.feather > 0 else 0
        reach = k + int(np.ceil(4 * self.feather / 2)) + 2
        height, width = background.shape[:2]
        x0, y0 = np.clip(np.floor(verts.min(0)).astype(int) - reach, 0, [width, height])
        x1, y1 = np.clip(np.ceil(verts.max(0)).astype(int) + reach + 1, 0, [width, height])
        out = background.copy()
        if x1 <= x0 or y1 <= y0:  # the mesh lies outside the frame
            return out
        map_x, map_y, tri_map = w.reference_maps(verts - (x0, y0), (y1 - y0, x1 - x0))
        painted = cv2.remap(ref, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if painted.ndim == 2:
            painted = painted[:, :, None]
        mask = (tri_map >= 0).astype(np.float32)
        if self.feather > 0:
            mask = cv2.erode(mask, np.ones((k, k), np.uint8))
            mask = cv2.GaussianBlur(mask, (0, 0), self.feather / 2)
        _blend(out[y0:y1, x0:x1] if out.ndim == 3 else out[y0:y1, x0:x1, None], painted, mask)
        return out


def colour_correction(model: AAM, image: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel (gain, offset) mapping the model's mean appearance onto the texture of ``image``
    under ``shape``. Synthesised AAM vectors keep little of any one frame's lighting (a network
    predicts near the mean appearance), so this brings them to the frame they are painted into."""
    real = model.texture(image, shape).reshape(-1, model.channels).astype(float)
    mean = model.texture_mean.reshape(-1, model.channels).astype(float)
    gain, offset = np.ones(model.channels), np.zeros(model.channels)
    for k in range(model.channels):
        a = np.column_stack([mean[:, k], np.ones(len(mean))])
        (gain[k], offset[k]), *_ = np.linalg.lstsq(a, real[:, k], rcond=None)
    return gain.astype(np.float32), offset.astype(np.float32)


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    out = frame.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 20), (0, 0, 0), -1)
    cv2.putText(out, text, (5, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def write_video(
    path: str | os.PathLike,
    frames: list[np.ndarray],
    frame_rate: float,
    audio: np.ndarray | None = None,
    sample_rate: int = 16000,
    crf: int = 18,
) -> None:
    """H.264 mp4 (even width and height) with optional mono int16 audio as AAC."""
    import av

    from vsynth.utils.fileio import atomic_path

    h, w = frames[0].shape[:2]
    h2, w2 = h + h % 2, w + w % 2
    with atomic_path(path) as tmp:
        with av.open(str(tmp), "w", format="mp4") as container:
            vs = container.add_stream("libx264", rate=Fraction(frame_rate).limit_denominator(1001))
            vs.width, vs.height, vs.pix_fmt = w2, h2, "yuv420p"
            vs.options = {"crf": str(crf), "preset": "veryfast", "x264-params": "mbtree=0"}
            astream = None
            if audio is not None:
                astream = container.add_stream("aac", rate=sample_rate)
                astream.layout = "mono"
            for k, f in enumerate(frames):
                if (h2, w2) != (h, w):
                    f = cv2.copyMakeBorder(f, 0, h2 - h, 0, w2 - w, cv2.BORDER_REPLICATE)
                vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="bgr24")
                vf.pts = k
                for packet in vs.encode(vf):
                    container.mux(packet)
            for packet in vs.encode():
                container.mux(packet)
            if astream is not None:
                samples = np.asarray(audio, np.int16)
                for i in range(0, len(samples), 1024):
                    chunk = samples[i : i + 1024]
                    af = av.AudioFrame.from_ndarray(chunk[None, :], format="s16", layout="mono")
                    af.sample_rate = sample_rate
                    af.pts = i
                    af.time_base = Fraction(1, sample_rate)
                    for packet in astream.encode(af):
                        container.mux(packet)
                for packet in astream.encode():
                    container.mux(packet)

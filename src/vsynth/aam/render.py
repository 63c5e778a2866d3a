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
from vsynth.utils.fileio import atomic_path


@njit(cache=True, boundscheck=False)
def _lerp(t, a, b):
    """a + t (b - a) with one rounding of t (b - a) + a to float32 (a fused multiply-add)."""
    return np.float32(np.float64(t) * np.float64(b - a) + np.float64(a))


@njit(cache=True, boundscheck=False)
def _paint_region(region, tri_map, table, ref, mask, rows, cols, tex):
    """Lay the texture ``tex`` (P, C) into the reference image ``ref`` (h, w, C) float32 at its mesh
    pixels (``rows``, ``cols``; float32 as numpy's assignment rounds), then paint ``ref`` into
    ``region`` (uint8, in place) through each pixel's triangle's affine map (row tri_map + 1 of
    ``table``), blended with ``mask``:
    region = uint8(clip(region * (1 - mask) + painted * mask + 0.5, 0, 255)), a one-channel texture
    into every channel. The sampling is cv2.remap's for a float32 image (float32 coordinates, the
    border replicated, bilinear as two fused lerps along x and one along y) and the blend is float32,
    so that the result is what the maps, cv2.remap and the blend gave one after another; pixels the
    mask leaves out are skipped (the blend leaves them as they are)."""
    for i in range(rows.shape[0]):
        for ch in range(tex.shape[1]):
            ref[rows[i], cols[i], ch] = np.float32(tex[i, ch])
    rh, rw, cn = ref.shape
    grey = cn == 1
    one, half, zero, top = np.float32(1.0), np.float32(0.5), np.float32(0.0), np.float32(255.0)
    for y in range(region.shape[0]):
        for x in range(region.shape[1]):
            m = mask[y, x]
            if m == zero:
                continue
            c = table[tri_map[y, x] + 1]
            fx = np.float32(c[0] * x + c[1] * y + c[2])
            fy = np.float32(c[3] * x + c[4] * y + c[5])
            fx0, fy0 = np.floor(fx), np.floor(fy)
            a, b = fx - fx0, fy - fy0
            x0, y0 = int(fx0), int(fy0)
            xa, xb = min(max(x0, 0), rw - 1), min(max(x0 + 1, 0), rw - 1)
            ya, yb = min(max(y0, 0), rh - 1), min(max(y0 + 1, 0), rh - 1)
            keep = one - m
            for k in range(region.shape[2]):
                ch = 0 if grey else k
                top_row = _lerp(a, ref[ya, xa, ch], ref[ya, xb, ch])
                p = _lerp(b, top_row, _lerp(a, ref[yb, xa, ch], ref[yb, xb, ch]))
                v = np.float32(region[y, x, k]) * keep + p * m + half
                region[y, x, k] = np.uint8(min(max(v, zero), top))


class Renderer:
    """Paints AAM vectors into frames. With a ``reference`` (a frame and its 34-point shape, e.g. the
    speaker background), the rendered texture gets the per-channel gain and offset that map the
    model's mean appearance onto that frame's (:func:`colour_correction`): the AAM vector gives
    the mouth's shape and appearance, the frame its lighting and colour."""

    block = 1000  # frames whose algebra paint_frames does at once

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
        self.base = np.ascontiguousarray(self.base)
        self._rows, self._cols = w.pixel_rows.astype(np.intp), w.pixel_cols.astype(np.intp)  # the mesh's pixels

    def paint(
        self, c: np.ndarray, pose: np.ndarray, background: np.ndarray, photometric: np.ndarray | None = None
    ) -> np.ndarray:
        """Render AAM vector ``c`` at ``pose`` over a BGR ``background`` frame, under a frame's own
        (C, 2) texture gain and bias where given (a tracked frame's lighting, which a model with
        photometric normalisation keeps out of ``c``), else the renderer's colour correction."""
        return self.paint_frames(
            np.asarray(c, float)[None], np.asarray(pose, float)[None], background,
            None if photometric is None else np.asarray(photometric)[None],
        )[0]

    def paint_frames(
        self, c: np.ndarray, pose: np.ndarray, background: np.ndarray, photometric: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """Render the AAM vectors ``c`` (T, dim) at ``pose`` (one (4,) for every frame, or (T, 4)) over
        ``background``, a frame each: the frames of :meth:`paint`, with the model's algebra (decoding,
        shapes, textures, the triangles' affine maps) done for ``block`` frames at a time (which bounds
        its memory: a block's textures are 45 MB for a colour model of 3,700 pixels)."""
        c = np.asarray(c, float)
        pose = np.asarray(pose, float)
        frames = []
        for s in range(0, len(c), self.block):
            e = s + self.block
            frames += self._paint_block(c[s:e], pose if pose.ndim == 1 else pose[s:e], background,
                                        None if photometric is None else photometric[s:e])
        return frames

    def _paint_block(
        self, c: np.ndarray, pose: np.ndarray, background: np.ndarray, photometric: np.ndarray | None
    ) -> list[np.ndarray]:
        model, w = self.model, self.model.warp
        p, b_a = model.decode(c)
        if pose.ndim == 1:
            shapes = model.shape_from_params(p, pose)
        else:
            shapes = np.stack([model.shape_from_params(p[t], pose[t]) for t in range(len(c))])
        if photometric is not None:  # each frame under its own gain and bias
            tex = np.stack([model.texture_from_params(b_a[t], photometric[t]) for t in range(len(c))])
            tex = tex.reshape(len(c), w.num_pixels, model.channels)
        else:
            tex = model.texture_from_params(b_a).reshape(len(c), w.num_pixels, model.channels) * self.gain + self.offset
        verts = model.margin @ shapes  # (T, V, 2)
        # Only the region around the mesh changes: the mesh's bounding box, widened by the reach of
        # the mask's erosion and blur (outside it the mask is zero and the frame is the background).
        k = int(2 * round(self.feather) + 1) if self.feather > 0 else 0
        reach = k + int(np.ceil(4 * self.feather / 2)) + 2
        height, width = background.shape[:2]
        lo = np.clip(np.floor(verts.min(1)).astype(int) - reach, 0, [width, height])  # (T, 2): x0, y0
        hi = np.clip(np.ceil(verts.max(1)).astype(int) + reach + 1, 0, [width, height])
        local = verts - lo[:, None, :]
        tables = w.affine_tables(local)
        frames = []
        # the texture image: outside the mesh the mean texture, which no frame changes, so one copy
        # serves the block (each frame overwrites every mesh pixel)
        ref = self.base.copy()
        for t in range(len(c)):
            out = background.copy()
            (x0, y0), (x1, y1) = lo[t], hi[t]
            if x1 <= x0 or y1 <= y0:  # the mesh lies outside the frame
                frames.append(out)
                continue
            tri_map = w.triangle_map(local[t], (y1 - y0, x1 - x0))
            mask = (tri_map >= 0).astype(np.float32)
            if self.feather > 0:
                mask = cv2.erode(mask, np.ones((k, k), np.uint8))
                mask = cv2.GaussianBlur(mask, (0, 0), self.feather / 2)
            region = out[y0:y1, x0:x1] if out.ndim == 3 else out[y0:y1, x0:x1, None]
            _paint_region(region, tri_map, tables[t], ref, mask, self._rows, self._cols, tex[t])
            frames.append(out)
        return frames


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


# x264 at constant quality: veryfast without its partition search and adaptive B-frame decision, 39%
# less encoding time on one core for the same quality and size on rendered GRID frames (PSNR -0.01
# dB, SSIM -0.0004, size -0.1%; docs/speed.md, tests/bench/x264_settings.py). The viewing tests'
# constant bitrate keeps plain veryfast.
X264_PARAMS = "mbtree=0:partitions=none:b-adapt=0"


def i420_planes(yuv: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views of the Y, U and V planes of an I420 frame (OpenCV's (3 H / 2, W) layout, H and W even)."""
    flat = yuv.reshape(-1)
    n, c = height * width, (height // 2) * (width // 2)
    return (flat[:n].reshape(height, width), flat[n : n + c].reshape(height // 2, width // 2),
            flat[n + c : n + 2 * c].reshape(height // 2, width // 2))


def i420_masks(mask: np.ndarray, height: int, width: int) -> list[tuple[np.ndarray, tuple[int, int, int, int]]]:
    """A frame's (H, W) motion weights (face_motion.person_mask) for each I420 plane, with the box of
    its non-zero weights: the weights themselves for Y, their 2 x 2 means for U and V."""
    import cv2

    from vsynth.aam.face_motion import mask_box

    chroma = cv2.resize(np.asarray(mask, np.float32), (width // 2, height // 2), interpolation=cv2.INTER_AREA)
    return [(np.asarray(mask, np.float32), mask_box(mask))] + [(chroma, mask_box(chroma))] * 2


def warp_i420(yuv: np.ndarray, m: np.ndarray, height: int, width: int, masks=None) -> np.ndarray:
    """An I420 frame moved by the 2 x 3 affine ``m`` of its luma coordinates (bilinear, the border
    replicated): the luma plane by ``m``, each chroma plane by the same motion at half resolution (a
    chroma sample of OpenCV's conversion, the mean of 2 x 2 pixels, sits at luma 2 q + 1/2). Half
    the work of moving the BGR frame before its conversion; the two differ by the rounding of the
    chroma (50 dB or better on rendered GRID frames). ``masks`` (:func:`i420_masks`): each plane
    moved only under its weights (face_motion.moved_inside), the rest as it was."""
    import cv2

    from vsynth.aam.face_motion import moved_inside

    m = np.asarray(m, float)
    out = np.empty_like(yuv)
    chroma = np.hstack([m[:, :2], ((m[:, 2] + (m[:, :2] - np.eye(2)) @ [0.5, 0.5]) / 2)[:, None]])
    planes = zip(i420_planes(yuv, height, width), i420_planes(out, height, width), (m, chroma, chroma),
                 masks or [None] * 3)
    for src, dst, a, weights in planes:
        if weights is None:
            cv2.warpAffine(src, a, (src.shape[1], src.shape[0]), dst=dst, flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
        else:
            moved_inside(src, a, *weights, out=dst)
    return out


def write_video(
    path: str | os.PathLike,
    frames: list[np.ndarray],
    frame_rate: float,
    audio: np.ndarray | None = None,
    sample_rate: int = 16000,
    crf: int = 18,
    constant_kbps: int | None = None,
    audio_kbps: int | None = None,
    x264_params: str = X264_PARAMS,
    warps: np.ndarray | None = None,
    warp_mask: np.ndarray | None = None,
) -> None:
    """H.264 mp4 (even width and height; yuv420p) of BGR frames, with optional int16 audio as AAC:
    ``audio`` of shape (samples,) or (samples, channels), one or two channels, at ``sample_rate``.
    The index (moov) comes first ("fast start"), so that a browser plays the file while it loads.
    The video is at constant quality ``crf``, or with ``constant_kbps`` at a constant bitrate
    (x264's CBR with filler, a 0.1 s buffer: the viewing tests' stimuli); ``audio_kbps`` sets AAC's;
    ``x264_params``: x264's own settings on top of its ``veryfast`` preset at constant quality.
    ``warps``: a 2 x 3 affine per frame (the head's motion) that moves the frame as
    cv2.warpAffine would, done on its encoder planes (:func:`warp_i420`); ``warp_mask``: (H, W)
    weights of that motion (face_motion.person_mask: the speaker moves, the backdrop stays)."""
    import av

    h, w = frames[0].shape[:2]
    h2, w2 = h + h % 2, w + w % 2
    if warps is not None and len(warps) != len(frames):
        raise ValueError(f"{path}: {len(warps)} head motions for {len(frames)} frames")
    masks = None
    if warps is not None and warp_mask is not None:
        if warp_mask.shape != (h, w):
            raise ValueError(f"{path}: a motion mask of {warp_mask.shape} for frames of {(h, w)}")
        padded = cv2.copyMakeBorder(np.asarray(warp_mask, np.float32), 0, h2 - h, 0, w2 - w, cv2.BORDER_REPLICATE)
        masks = i420_masks(padded, h2, w2)
    with atomic_path(path) as tmp:
        with av.open(str(tmp), "w", format="mp4", container_options={"movflags": "+faststart"}) as container:
            vs = container.add_stream("libx264", rate=Fraction(frame_rate).limit_denominator(1001))
            vs.width, vs.height, vs.pix_fmt = w2, h2, "yuv420p"
            vs.options = {"crf": str(crf), "preset": "veryfast", "x264-params": x264_params}
            if constant_kbps:
                bits = constant_kbps * 1000
                vs.bit_rate = bits
                vs.options = {
                    "preset": "veryfast",
                    "maxrate": str(bits),
                    "minrate": str(bits),
                    "bufsize": str(bits // 10),
                    "x264-params": "nal-hrd=cbr:force-cfr=1:mbtree=0",
                }
            astream = None
            if audio is not None:
                samples = np.asarray(audio, np.int16)
                samples = samples.reshape(len(samples), -1)
                if samples.shape[1] not in (1, 2):
                    raise ValueError(f"{path}: audio of {samples.shape[1]} channels (one or two are muxed)")
                layout = "mono" if samples.shape[1] == 1 else "stereo"
                astream = container.add_stream("aac", rate=sample_rate)
                astream.layout = layout
                if audio_kbps:
                    astream.bit_rate = audio_kbps * 1000
            for k, f in enumerate(frames):
                if (h2, w2) != (h, w):
                    f = cv2.copyMakeBorder(f, 0, h2 - h, 0, w2 - w, cv2.BORDER_REPLICATE)
                # OpenCV's BGR -> I420 (BT.601, studio range, 2 x 2 chroma means), the matrix every
                # decoder assumes; faster than the encoder's own conversion, and closer to the frames
                # once decoded (44.1 against 41.4 dB PSNR on rendered GRID frames).
                # (the encoder reads the planes in place: no copy into a frame of the library's own)
                yuv = cv2.cvtColor(f, cv2.COLOR_BGR2YUV_I420)
                if warps is not None:
                    yuv = warp_i420(yuv, warps[k], h2, w2, masks)
                vf = av.VideoFrame.from_numpy_buffer(yuv, format="yuv420p")
                vf.pts = k
                for packet in vs.encode(vf):
                    container.mux(packet)
            for packet in vs.encode():
                container.mux(packet)
            if astream is not None:
                for i in range(0, len(samples), 1024):
                    chunk = np.ascontiguousarray(samples[i : i + 1024])
                    af = av.AudioFrame.from_ndarray(chunk.reshape(1, -1), format="s16", layout=layout)
                    af.sample_rate = sample_rate
                    af.pts = i
                    af.time_base = Fraction(1, sample_rate)
                    for packet in astream.encode(af):
                        container.mux(packet)
                for packet in astream.encode():
                    container.mux(packet)

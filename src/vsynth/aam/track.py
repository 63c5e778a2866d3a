"""Tracking a video with an AAM: fit every frame from the previous one, re-initialise from the
face detector when the fit error jumps, and resample the per-frame features to the modelling rate
(100 fps shipped)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass

import cv2
import numpy as np

from vsynth.aam.detect import NoFaceError, landmarks68, to34
from vsynth.aam.fit import FitResult, Fitter
from vsynth.aam.model import AAM


@dataclass
class Track:
    features: np.ndarray  # (T, dim) AAM vectors
    landmarks: np.ndarray  # (T, 34, 2)
    pose: np.ndarray  # (T, 4) similarity (a, b, tx, ty)
    error: np.ndarray  # (T,) fit residual
    photometric: np.ndarray  # (T, C, 2) each frame's per-channel texture gain and bias (the lighting)
    reinits: int  # re-initialisations after the first frame
    lost: int  # frames where no fit succeeded and the previous frame's fit was kept


def track_frames(
    frames: list[np.ndarray],
    model: AAM,
    fitter: Fitter,
    name: str,
    reinit_factor: float = 2.0,
    reinit_floor: float = 4.0,
) -> Track:
    """Track BGR frames. The track starts at the first frame where the detector finds a face and
    runs forwards to the end; earlier frames (some GRID clips open with blank or fading-in frames)
    hold the first fit and count as lost.
    A video where no frame shows a face raises NoFaceError naming ``name``."""
    greys = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    first, start_shape = None, None
    for k, frame in enumerate(frames):
        pts = landmarks68(frame)
        if pts is not None:
            first, start_shape = k, to34(pts)
            break
    if first is None:
        raise NoFaceError(f"{name}: no detectable face in any of its {len(frames)} frames")
    n = len(frames)
    feats = np.zeros((n, model.dim), np.float32)
    shapes = np.zeros((n, 34, 2), np.float32)
    poses = np.zeros((n, 4), np.float32)
    errors = np.zeros(n, np.float32)
    photometric = np.zeros((n, model.channels, 2), np.float32)
    counts = {"reinits": 0, "lost": 0}

    def run(order: list[int], shape: np.ndarray, prev: FitResult | None) -> FitResult:
        history: list[float] = []
        for k in order:
            r = fitter.fit(greys[k], shape)
            typical = statistics.median(history[-25:]) if history else reinit_floor  # np.median's value, 1/8 the time
            threshold = max(reinit_factor * typical, reinit_floor)
            if not np.isfinite(r.error) or (prev is not None and r.error > threshold):
                pts = landmarks68(frames[k])
                if pts is not None:
                    r2 = fitter.fit(greys[k], to34(pts))
                    if r2.error < r.error:
                        r = r2
                        counts["reinits"] += prev is not None
            if not np.isfinite(r.error) or (prev is not None and r.error > threshold):
                if prev is None:
                    raise NoFaceError(f"{name}: frame {k} shows a face that the model cannot fit")
                # Neither the previous shape nor the detector gives an acceptable fit (a blank or
                # fading frame, a face out of view): hold the previous frame's fit.
                r = prev
                counts["lost"] += 1
            prev = r
            history.append(r.error)
            shape = r.shape
            tex = model.texture(frames[k], r.shape)
            photometric[k] = model.photometric_params(tex)
            feats[k] = model.encode(r.p, model.texture_params(tex, photometric[k]))
            shapes[k], poses[k], errors[k] = r.shape, r.q, r.error
        return prev

    run(list(range(first, n)), start_shape, None)
    # Frames before the first detectable face (blank or fading-in frames) hold the first fit.
    for stream in (feats, shapes, poses, errors, photometric):
        stream[:first] = stream[first]
    counts["lost"] += first
    return Track(feats, shapes, poses, errors, photometric, counts["reinits"], counts["lost"])


def upsample(values: np.ndarray, video_rate: float, target_rate: float) -> np.ndarray:
    """Resample per-video-frame values to ``target_rate`` by cubic-spline interpolation.

    Video frame k stands for the time (k + 0.5) / video_rate (its centre); output frame n for
    (n + 0.5) / target_rate; the output covers the video's duration, round(T * target / video_rate)
    frames; times before the first or after the last frame centre take the end values.
    """
    from scipy.interpolate import CubicSpline

    values = np.asarray(values, float)
    num_in = len(values)
    num_out = int(round(num_in * target_rate / video_rate))
    t_in = (np.arange(num_in) + 0.5) / video_rate
    t_out = np.clip((np.arange(num_out) + 0.5) / target_rate, t_in[0], t_in[-1])
    if num_in == 1:
        return np.repeat(values, num_out, axis=0)
    flat = values.reshape(num_in, -1)
    spline = CubicSpline(t_in, flat, axis=0, bc_type="not-a-knot" if num_in > 3 else "natural")
    return spline(t_out).reshape((num_out,) + values.shape[1:])


def downsample(values: np.ndarray, source_rate: float, video_rate: float, num_frames: int) -> np.ndarray:
    """The inverse of :func:`upsample`: values at the centres of ``num_frames`` video frames."""
    values = np.asarray(values, float)
    t_in = (np.arange(len(values)) + 0.5) / source_rate
    t_out = np.clip((np.arange(num_frames) + 0.5) / video_rate, t_in[0], t_in[-1])
    flat = values.reshape(len(values), -1)
    return not_a_knot_spline(t_in, flat, t_out).reshape((num_frames,) + values.shape[1:])


def not_a_knot_spline(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """scipy's ``CubicSpline(x, y, axis=0)(t)`` (not-a-knot ends) for increasing knots ``x`` and
    ``t`` within them: the knots' slopes from the same tridiagonal system, then the cubic Hermite
    pieces. Without scipy.interpolate, whose import alone took 0.35-0.6 s of every render's start
    (a one-sentence ``vsynth say``); tests/test_aam.py checks it against scipy. Fewer than four
    knots go to scipy (its own special cases)."""
    n = len(x)
    y = np.asarray(y, float)
    if n < 4:
        from scipy.interpolate import CubicSpline

        return CubicSpline(x, y, axis=0)(t)
    from scipy.linalg import solve_banded

    h = np.diff(x)
    s = np.diff(y, axis=0) / h[:, None]
    ab = np.zeros((3, n))  # the banded matrix: ab[0] above, ab[1] on, ab[2] below the diagonal
    b = np.empty_like(y)
    ab[0, 2:] = h[:-1]
    ab[1, 1:-1] = 2 * (h[:-1] + h[1:])
    ab[2, :-2] = h[1:]
    b[1:-1] = 3 * (h[1:, None] * s[:-1] + h[:-1, None] * s[1:])
    d = x[2] - x[0]
    ab[1, 0], ab[0, 1] = h[1], d
    b[0] = ((h[0] + 2 * d) * h[1] * s[0] + h[0] ** 2 * s[1]) / d
    d = x[-1] - x[-3]
    ab[1, -1], ab[2, -2] = h[-2], d
    b[-1] = (h[-1] ** 2 * s[-2] + (2 * d + h[-1]) * h[-2] * s[-1]) / d
    m = solve_banded((1, 1), ab, b, overwrite_ab=True, overwrite_b=True, check_finite=False)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
    dt = (t - x[k])[:, None]
    hk = h[k][:, None]
    c2 = (3 * s[k] - 2 * m[k] - m[k + 1]) / hk
    c3 = (m[k] + m[k + 1] - 2 * s[k]) / hk**2
    return y[k] + dt * (m[k] + dt * (c2 + dt * c3))

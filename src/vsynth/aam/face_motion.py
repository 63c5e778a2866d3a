"""The rest of the face (issue 41): the speaker's own head motion and blinks, learnt from the training
videos and laid over rendered frames, so that a synthesised video is not a talking photograph.

Learnt (:func:`learn`) from dlib's 68 points on every frame of a seeded subset of the training videos
(the same detector and the same measures as stage 13's scores, src/vsynth/scoring/renders.py):

- **Head motion**: each frame's similarity from the video's median nose and eye corners to its own
  (log scale, angle, the centroid's shift in x and y). The AAM's own pose is not used: it is fitted
  to the lips and jaw, so it moves when the jaw opens. Each of the four is modelled as an AR(2)
  process, its coefficients fitted by least squares to the videos' centred series, its innovation
  scaled so that simulated series of the videos' length vary as much within a video as the
  speaker's do.
- **Blinks**: the eye aspect ratio's blinks (Soukupová & Čech 2016, :func:`blink_events`): their rate
  a second, the durations seen, the shortest gap between two. Synthesis draws blinks as a Poisson
  process of that rate (no two closer than the shortest gap), each of a duration drawn from those
  seen, the lids shutting over its first quarter, shut over the second, opening over the second half.

- **The speaker's outline** on the background frame (:func:`person_polygon`): GrabCut seeded by
  the face's 68 points (the face sure, the head, hair, neck and shoulders likely, the rest likely
  backdrop), kept as a polygon. Where the camera is still the backdrop does not move with the head.

Laid over (:func:`apply`) a video's frames rendered at the speaker background's pose: each blink
warps the background's eyes (the skin above each upper lid stretched down over the eye, column by
column, to the lower lid), then the speaker (the face and the mouth painted on it together) is moved
by the frame's head similarity about the background's nose and eye corners, inside the outline
widened and feathered into the backdrop (:func:`person_mask`; the whole frame for a model without
an outline). The motion of a video is drawn from a generator seeded by its utterance id and the
model's seed: the same video again is the same bytes."""

from __future__ import annotations

import json
import os
import zlib
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from vsynth.scoring.renders import (
    LEFT_EYE,
    RIGHT_EYE,
    STABLE,
    blink_events,
    eye_aspect_ratio,
    stable_motion,
    video_landmarks,
)

AR_ORDER = 2
BURN_IN = 100  # frames simulated and dropped before a video's first
BLINK_BURN_IN = 20.0  # seconds of blinks drawn before a video's first frame


class FaceMotionError(ValueError):
    """A face-motion model that cannot be learnt or read; the message names the file or the cause."""


@dataclass
class FaceMotion:
    fps: float
    ar: list[list[float]]  # (4, AR_ORDER) coefficients of log scale, angle, shift x, shift y
    noise: list[float]  # (4,) innovation standard deviations
    within_std: list[float]  # (4,) the speaker's mean within-video standard deviation of each
    blink_rate: float  # blinks a second
    blink_frames: list[int]  # the durations seen (frames at fps)
    blink_gap: float  # seconds, the shortest gap seen between two blinks' starts
    eyes: list[list[float]]  # (12, 2) dlib 36-47 on the background frame
    origin: list[float]  # (2,) the background's stable centroid, the head's pivot
    seed: int
    videos: int  # the videos it was learnt from
    seconds: float
    shut_eyes_cost: float  # how far the chosen blink's open eyes were from the background's (grey levels; -1: none)
    # the speaker's outline on the background (x, y) px, which the head's motion moves; [] (a model of
    # before, or a frame the segmentation failed on): the whole frame moves
    person: list = field(default_factory=list)

    def save(self, path: str | os.PathLike) -> None:
        from vsynth.utils.fileio import atomic_write

        with atomic_write(path) as f:
            json.dump(asdict(self), f, indent=1)

    @classmethod
    def load(cls, path: str | os.PathLike) -> FaceMotion:
        try:
            d = json.loads(Path(path).read_text(encoding="utf-8"))
            return cls(**d)
        except (OSError, json.JSONDecodeError, TypeError) as e:
            raise FaceMotionError(f"{path}: not a face-motion model ({e})") from None


def shut_eyes_path(path: str | os.PathLike) -> str:
    """Where the shut-eyes patch of a model saved at ``path`` lies: <stem>_shut_eyes.png beside it."""
    p = str(path)
    return (p[: -len(".json")] if p.endswith(".json") else p) + "_shut_eyes.png"


def load_model(path: str | os.PathLike) -> tuple[FaceMotion, np.ndarray | None]:
    """A saved model and its shut-eyes patch (None for a model without blinks)."""
    import cv2

    model = FaceMotion.load(path)
    if model.blink_rate <= 0:
        return model, None
    shut = cv2.imread(shut_eyes_path(path), cv2.IMREAD_COLOR)
    if shut is None:
        raise FaceMotionError(f"{shut_eyes_path(path)}: the model's shut-eyes patch is missing or unreadable")
    return model, shut


def fit_ar(series: list[np.ndarray], order: int = AR_ORDER) -> tuple[np.ndarray, float]:
    """Least-squares AR(order) coefficients and innovation std of centred 1-D series, pooled."""
    rows, targets = [], []
    for x in series:
        x = x[np.isfinite(x)]
        x = x - x.mean() if len(x) else x
        for t in range(order, len(x)):
            rows.append(x[t - order:t][::-1])
            targets.append(x[t])
    if len(rows) < 4 * order:
        raise FaceMotionError(f"too few frames ({len(rows)}) to fit the head's AR({order})")
    a, b = np.array(rows), np.array(targets)
    phi, *_ = np.linalg.lstsq(a, b, rcond=None)
    roots = np.roots(np.r_[1.0, -phi])
    if np.any(np.abs(roots) >= 0.999):  # keep it stationary: shrink towards white noise
        phi = phi * 0.98 / max(np.abs(roots).max(), 1e-9) ** order
    return phi, float(np.std(b - a @ phi))


def simulate_ar(phi: np.ndarray, noise: float, n: int, rng: np.random.Generator) -> np.ndarray:
    order = len(phi)
    e = rng.normal(0.0, noise, n + BURN_IN)
    x = np.zeros(n + BURN_IN)
    for t in range(order, n + BURN_IN):
        x[t] = phi @ x[t - order:t][::-1] + e[t]
    return x[BURN_IN:]


def read_video_motion(path: str) -> dict | None:
    """One training video's head motion, blinks and blink frames (the open frame before each blink and
    its most shut one, with their eye points), or None where no face is found."""
    from vsynth.media import read_video

    frames = read_video(path)
    lm = video_landmarks(path, frames=frames)
    found = np.isfinite(lm.points).all(axis=(1, 2))
    if not found.any():
        return None
    ear = eye_aspect_ratio(lm.points)
    events = blink_events(ear)
    eyes_of = lm.points[:, np.r_[LEFT_EYE, RIGHT_EYE]]
    candidates = []
    for start, length in events:
        shut = start + int(np.nanargmin(ear[start:start + length]))
        before = [k for k in range(start - 1, -1, -1) if found[k] and ear[k] >= np.nanmedian(ear)]
        if before and found[shut]:
            candidates.append((frames[before[0]], eyes_of[before[0]], frames[shut], eyes_of[shut]))
    return {"motion": stable_motion(lm.points), "events": events, "fps": lm.fps,
            "seconds": len(lm.points) / lm.fps, "candidates": candidates}


def learn(
    videos: list[str], background: np.ndarray, background_points: np.ndarray, seed: int = 0, log=None,
    nj: int = 1,
) -> tuple[FaceMotion, np.ndarray]:
    """The model of the module docstring from videos (paths; read by ``nj`` processes) and the
    background frame with dlib's 68 points on it; and the shut-eyes patch of :func:`closed_eyes_patch`."""
    import sys

    from tqdm import tqdm

    progress = {"desc": "face_motion", "total": len(videos), "file": sys.stderr, "mininterval": 5}
    if nj > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(nj) as pool:
            read = list(tqdm(pool.imap(read_video_motion, list(videos)), **progress))
    else:
        read = [read_video_motion(p) for p in tqdm(videos, **progress)]
    motions, events, fps, seconds, candidates = [], [], None, 0.0, []
    for path, r in zip(videos, read):
        if r is None:
            if log:
                print(f"face_motion: WARNING: no face in {path}; not used", file=log)
            continue
        fps = fps or r["fps"]
        motions.append(r["motion"])
        events.append(r["events"])
        seconds += r["seconds"]
        candidates += r["candidates"]
    if not motions:
        raise FaceMotionError(f"no face in any of {len(videos)} videos")
    lengths = [len(m) for m in motions]
    ar, noise, within = [], [], []
    rng = np.random.default_rng(seed)
    for d in range(4):
        phi, sigma = fit_ar([m[:, d] for m in motions])
        real = float(np.mean([np.nanstd(m[:, d]) for m in motions]))
        sims = [simulate_ar(phi, sigma, n, rng).std() for n in lengths[:200]]
        scale = real / max(float(np.mean(sims)), 1e-12)  # the within-video variation, as the speaker's
        ar.append(phi.tolist())
        noise.append(sigma * scale)
        within.append(real)
    durations = [length for ev in events for _, length in ev]
    gaps = [(b[0] - a[0]) / fps for ev in events for a, b in zip(ev, ev[1:])]
    eyes = np.asarray(background_points, float)[np.r_[LEFT_EYE, RIGHT_EYE]]
    shut, cost = closed_eyes_patch(candidates, background, eyes)
    if shut is None:  # a speaker who never blinked here (or a synthetic face): the head moves, the eyes stay
        durations = []
        if log:
            print("face_motion: WARNING: no blink seen in the training videos: the renders will not blink", file=log)
    person = person_polygon(background, background_points)
    if not person and log:
        print("face_motion: WARNING: the speaker's outline was not found on the background: the head's motion "
              "moves the whole frame", file=log)
    return FaceMotion(
        fps=float(fps), ar=ar, noise=noise, within_std=within, blink_rate=len(durations) / seconds,
        blink_frames=sorted(durations) or [4], blink_gap=float(min(gaps)) if gaps else 1.0,
        eyes=eyes.tolist(), origin=np.asarray(background_points, float)[STABLE].mean(0).tolist(),
        seed=int(seed), videos=len(motions), seconds=float(seconds),
        shut_eyes_cost=float(cost) if np.isfinite(cost) else -1.0, person=person,
    ), shut


def person_polygon(background: np.ndarray, points: np.ndarray) -> list[list[int]]:
    """The speaker's outline on the background frame (BGR) given dlib's 68 points on its face: GrabCut
    (5 iterations) from the face's hull as sure foreground, an ellipse over the head and hair and a
    trapezoid from the chin widening to the frame's bottom (neck and shoulders) as likely foreground,
    a band around them as likely backdrop and the rest as backdrop; the region that holds the chin,
    its outer contour simplified to 1 px. [] where it covers over 90% of the frame (no backdrop to keep
    still) or under 1.5 times the face's hull (no head, hair or shoulders told from the backdrop: a
    flat frame), where the whole frame moves."""
    import cv2

    h, w = background.shape[:2]
    pts = np.asarray(points, float)
    face_w = float(np.linalg.norm(pts[16] - pts[0]))
    top, chin = float(pts[17:27, 1].min()), pts[8]
    face_h = max(float(chin[1]) - top, 1.0)
    cx = float(pts[[0, 16], 0].mean())
    mask = np.full((h, w), cv2.GC_BGD, np.uint8)
    cv2.ellipse(mask, (int(round(cx)), int(round(top + 0.35 * face_h))),
                (max(int(0.85 * face_w), 1), max(int(1.05 * face_h), 1)), 0, 0, 360, int(cv2.GC_PR_FGD), -1)
    body = np.array([[cx - 0.6 * face_w, chin[1]], [cx + 0.6 * face_w, chin[1]], [cx + 2.2 * face_w, h],
                     [cx - 2.2 * face_w, h]]).round().astype(np.int32)
    cv2.fillConvexPoly(mask, body, int(cv2.GC_PR_FGD))
    reach = max(int(0.5 * face_w), 1) | 1
    band = cv2.dilate((mask == cv2.GC_PR_FGD).astype(np.uint8), np.ones((reach, reach), np.uint8))
    mask[(band > 0) & (mask == cv2.GC_BGD)] = cv2.GC_PR_BGD
    hull = cv2.convexHull(pts.round().astype(np.int32))
    cv2.fillConvexPoly(mask, hull, int(cv2.GC_FGD))
    try:
        cv2.grabCut(background, mask, None, np.zeros((1, 65)), np.zeros((1, 65)), 5, cv2.GC_INIT_WITH_MASK)
    except cv2.error:  # a flat frame: no colour model to fit
        return []
    fg = ((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)).astype(np.uint8)
    _, labels = cv2.connectedComponents(fg)
    cy, cx_ = min(max(int(chin[1]) - 2, 0), h - 1), min(max(int(chin[0]), 0), w - 1)
    if labels[cy, cx_] == 0:
        return []
    region = (labels == labels[cy, cx_]).astype(np.uint8)
    if region.mean() > 0.9 or region.sum() < 1.5 * cv2.contourArea(hull):
        return []
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    outline = cv2.approxPolyDP(max(contours, key=cv2.contourArea), 1.0, True)[:, 0]
    return outline.astype(int).tolist()


def person_mask(model: FaceMotion, shape_hw: tuple[int, int]) -> np.ndarray | None:
    """The weight (H, W) float32 of the head's motion for frames of ``shape_hw``: 1 over the speaker's
    outline widened by 6 px, falling linearly to 0 over the next 6 px of backdrop, so that the
    speaker's edge moves whole and only backdrop is blended; None for a model without an outline (the
    whole frame moves)."""
    if not model.person:
        return None
    return _person_mask(tuple(map(tuple, model.person)), tuple(shape_hw))


@lru_cache(maxsize=8)
def _person_mask(outline: tuple, shape_hw: tuple[int, int]) -> np.ndarray:
    import cv2

    region = np.zeros(shape_hw, np.uint8)
    cv2.fillPoly(region, [np.array(outline, np.int32)], 1)
    outside = cv2.distanceTransform((region == 0).astype(np.uint8), cv2.DIST_L2, 5)  # px from the outline
    mask = np.clip((12.0 - outside) / 6.0, 0.0, 1.0).astype(np.float32)
    mask.flags.writeable = False
    return mask


def _rng(model: FaceMotion, utt: str) -> np.random.Generator:
    return np.random.default_rng([model.seed, zlib.crc32(utt.encode("utf-8"))])


def head_track(model: FaceMotion, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 4) head motion: log scale, angle, shift x, shift y."""
    return np.stack([simulate_ar(np.array(model.ar[d]), model.noise[d], n, rng) for d in range(4)], 1)


def blink_profile(k: int, length: int) -> float:
    """The lids' closure at frame k of a blink of ``length`` frames: shutting over the first quarter,
    shut over the second, opening over the second half (eyes close faster than they open)."""
    shut_at, open_from = length / 4.0, length / 2.0
    if k < shut_at:
        return (k + 1) / (shut_at + 1)
    if k < open_from:
        return 1.0
    return max(0.0, (length - k) / (length - open_from + 1))


def blink_track(model: FaceMotion, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n,) lid closure, 0 open to 1 shut: Poisson blinks of the model's rate, gap and durations."""
    closure = np.zeros(n)
    if model.blink_rate <= 0:
        return closure
    mean_wait = max(1.0 / model.blink_rate - model.blink_gap, 1e-3)  # starts blink_rate a second in all
    t = -BLINK_BURN_IN  # the process runs from before the video: it starts anywhere between two blinks
    while True:
        t += model.blink_gap + rng.exponential(mean_wait)
        start = int(round(t * model.fps))
        if start >= n:
            return closure
        length = max(2, int(rng.choice(model.blink_frames)))
        for k in range(length):
            if 0 <= start + k < n:
                closure[start + k] = max(closure[start + k], blink_profile(k, length))


def eye_boxes(eyes: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray:
    """A feathered (H, W) weight over both eyes: an ellipse around each eye's six points, as wide as
    1.6 times the eye and as tall as the eye is wide (lid, lashes and the skin above)."""
    import cv2

    mask = np.zeros(shape_hw, np.float32)
    for eye in (eyes[:6], eyes[6:]):
        centre = eye.mean(0)
        width = np.linalg.norm(eye[3] - eye[0])
        cv2.ellipse(mask, (int(round(centre[0])), int(round(centre[1] - 0.1 * width))),
                    (int(round(0.8 * width)), int(round(0.5 * width))), 0.0, 0.0, 360.0, 1.0, -1)
        sigma = max(0.15 * width, 0.5)
    return cv2.GaussianBlur(mask, (0, 0), sigma)


def _eye_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 2 x 3 affine of the similarity mapping eye points ``src`` onto ``dst``."""
    from vsynth.scoring.renders import similarity

    scale, rot, shift = similarity(src, dst)
    return np.hstack([scale * rot, shift[:, None]])


def closed_eyes_patch(candidates: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                      background: np.ndarray, eyes: np.ndarray) -> tuple[np.ndarray | None, float]:
    """The speaker's own shut eyes for the background: of the blinks seen, (open frame, its eye points,
    the blink's most shut frame, its eye points) each, the one whose open eyes, mapped onto the
    background's by their points, look most like the background's (mean absolute difference under
    :func:`eye_boxes`); its shut frame mapped the same way, shifted by the two open frames' colour
    difference there. Returns the patch (background-sized) and that difference; (None, inf) where no
    blink was seen."""
    import cv2

    height, width = background.shape[:2]
    weight = eye_boxes(eyes, (height, width))[..., None]
    total = max(float(weight.sum()), 1e-9)
    best, best_cost = None, np.inf
    for open_frame, open_eyes, shut_frame, shut_eyes in candidates:
        m = _eye_similarity(open_eyes, eyes)
        warped = cv2.warpAffine(open_frame, m, (width, height), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
        cost = float((np.abs(warped - background) * weight).sum() / total / background.shape[2])
        if cost < best_cost:
            ms = _eye_similarity(shut_eyes, eyes)
            shut = cv2.warpAffine(shut_frame, ms, (width, height), flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
            offset = ((background.astype(np.float32) - warped) * weight).sum((0, 1)) / total
            best, best_cost = np.clip(shut + offset, 0, 255).astype(np.uint8), cost
    return best, best_cost


def close_eyes(frame: np.ndarray, shut: np.ndarray, weight: np.ndarray, closure: float) -> np.ndarray:
    """The frame with its eyes blended towards the shut-eyes patch by ``closure`` under ``weight``."""
    if closure <= 0:
        return frame
    rows, cols = np.flatnonzero(weight.any(1)), np.flatnonzero(weight.any(0))
    out = frame.copy()
    if not len(rows):
        return out
    # only the weight's bounding box is blended: outside it every pixel stays as it is (the same bytes)
    box = np.s_[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    a = (closure * weight[box])[..., None]
    out[box] = (frame[box].astype(np.float32) * (1 - a) + shut[box].astype(np.float32) * a + 0.5).astype(np.uint8)
    return out


def head_matrix(head: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The 2 x 3 affine of one head similarity (log scale, angle, shift) about ``origin``."""
    s, th, dx, dy = np.exp(head[0]), head[1], head[2], head[3]
    rot = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    o = np.asarray(origin, float)
    return np.hstack([rot, (o + [dx, dy] - rot @ o)[:, None]])


def warp_frame(frame: np.ndarray, m: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """The frame moved by the 2 x 3 affine ``m`` (bilinear, the border replicated); with a ``mask``
    (:func:`person_mask`), moved where it is 1, as it was where it is 0, blended between."""
    import cv2

    if mask is None:
        return cv2.warpAffine(frame, m, (frame.shape[1], frame.shape[0]), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)
    return moved_inside(frame, m, mask)


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(y0, y1, x0, x1) of the mask's non-zero weights."""
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if not len(rows):
        return 0, 0, 0, 0
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def moved_inside(image: np.ndarray, m: np.ndarray, mask: np.ndarray, box=None,
                 out: np.ndarray | None = None) -> np.ndarray:
    """``image`` (H, W[, C] uint8) moved by the affine ``m`` under ``mask`` (H, W) weights: only the
    mask's box is warped (the affine shifted to it) and blended (cv2.blendLinear); outside it the
    image is as it was. Written into ``out`` where given."""
    import cv2

    y0, y1, x0, x1 = box or mask_box(mask)
    if out is None:
        out = image.copy()
    else:
        out[:] = image
    if y1 <= y0 or x1 <= x0:
        return out
    shifted = np.array(m, float)
    shifted[:, 2] -= (x0, y0)
    moved = cv2.warpAffine(image, shifted, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    weight = np.ascontiguousarray(mask[y0:y1, x0:x1])
    out[y0:y1, x0:x1] = cv2.blendLinear(moved, np.ascontiguousarray(image[y0:y1, x0:x1]), weight, 1.0 - weight)
    return out


def apply(model: FaceMotion, frames: list[np.ndarray], utt: str, shut: np.ndarray | None = None) -> list[np.ndarray]:
    """A video's frames (rendered at the background's pose) with the model's blinks (given the shut-eyes
    patch, :meth:`FaceMotion.shut_eyes`) and head motion."""
    head, closure = tracks(model, len(frames), utt)
    return apply_tracks(model, frames, head, closure, shut)


def tracks(model: FaceMotion, num_frames: int, utt: str) -> tuple[np.ndarray, np.ndarray]:
    """The head motion and eyelid closure of a video of ``num_frames`` frames, drawn from the
    generator seeded by its utterance id (the same video every time)."""
    rng = _rng(model, utt)
    head = head_track(model, num_frames, rng)
    return head, blink_track(model, num_frames, rng)


def apply_tracks(model: FaceMotion, frames: list[np.ndarray], head: np.ndarray, closure: np.ndarray,
                 shut: np.ndarray | None = None) -> list[np.ndarray]:
    """:func:`apply` of frames given their rows of :func:`tracks` (a video drawn a few frames at a time)."""
    frames, moves = blink_tracks(model, frames, head, closure, shut)
    mask = person_mask(model, frames[0].shape[:2]) if len(frames) else None
    return [warp_frame(f, m, mask) for f, m in zip(frames, moves)]


def blink_tracks(model: FaceMotion, frames: list[np.ndarray], head: np.ndarray, closure: np.ndarray,
                 shut: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """:func:`apply_tracks` in two halves: the frames with their blinks, and each frame's head motion
    as the 2 x 3 affine that moves the speaker (:func:`warp_frame` under :func:`person_mask`, or
    ``write_video``'s ``warps`` and ``warp_mask``, which move the encoder's planes for less work)."""
    origin = np.asarray(model.origin, float)
    moves = np.array([head_matrix(h, origin) for h in head]).reshape(-1, 2, 3)
    if shut is None or not len(frames):
        return list(frames), moves
    weight = eye_boxes(np.asarray(model.eyes, float), frames[0].shape[:2])
    return [close_eyes(f, shut, weight, c) for f, c in zip(frames, closure)], moves


def blinks(model: FaceMotion, frames: list[np.ndarray], utt: str,
           shut: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """:func:`apply` in two halves (:func:`blink_tracks`): a video's frames with their blinks, and
    the head motion's affine of each."""
    head, closure = tracks(model, len(frames), utt)
    return blink_tracks(model, frames, head, closure, shut)

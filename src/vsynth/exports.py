"""Exports that animation tools import: one animated utterance written in the vocabulary of a game
engine, a DCC tool or a lip-sync tool, each format after its published spec.

=============  ==================================================================================
format         what it writes (spec)
=============  ==================================================================================
``openxr``     the 15 visemes of OpenXR's ``XR_META_face_tracking_visemes`` extension, named as its
               ``XrFaceTrackingVisemeMETA`` enum, one weight 0-1 each a frame (.json, or .csv)
               (https://registry.khronos.org/OpenXR/specs/1.1/html/xrspec.html#XR_META_face_tracking_visemes)
``arkit``      ARKit's blend shapes (``ARFaceAnchor.BlendShapeLocation``) in Live Link Face's CSV
               layout: ``Timecode,BlendShapeCount,`` then the 61 columns the app writes (52 blend
               shapes, head and eye rotations); vsynth fills the 22 of the jaw and mouth it
               measures, the others 0 (https://developer.apple.com/documentation/arkit/arfaceanchor/blendshapelocation,
               https://dev.epicgames.com/documentation/en-us/unreal-engine/live-link-face-importer)
``gltf``       glTF 2.0 (.gltf with its buffer embedded, or .glb): a small mouth mesh (the 34
               landmarks of the speaker at rest, triangulated, the mouth opening left open), one
               morph target a blend shape, named in ``mesh.extras.targetNames``, and an animation
               of the node's ``weights`` (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html)
``moho``       Moho's switch data file (``MohoSwitch1``), as Rhubarb Lip Sync's ``dat`` exporter
               writes it: a frame number (1-based) and a mouth shape a line
``papagayo``   a Papagayo-NG project (.pg2, its JSON ``version`` 2) with the CMU_39 phoneme set:
               one voice, its phrases, words and phonemes at frames (papagayo-ng's LipsyncDoc)
``rhubarb``    Rhubarb Lip Sync's JSON (``metadata``, ``mouthCues``), byte for byte as Rhubarb
               writes it (its JsonExporter): cues on its 100 Hz grid, times to 2 decimals
``rhubarb-tsv`` Rhubarb's TSV: a cue start and shape a line, closed by the end and X
``json``       vsynth's own animation document (schema ``vsynth.animation``, see docs/exports.md)
=============  ==================================================================================

Units: ARKit's, OpenXR's and glTF's weights are 0-1; Unity's blend-shape weights are 0-100
(``SkinnedMeshRenderer.SetBlendShapeWeight``), so ``weight_scale=100`` writes the CSV weights for
Unity (glTF's weights stay 0-1: glTF importers, Unity's included, scale them themselves). Left and
right are the face's own (ARKit's convention): ``mouthSmileLeft`` is the corner on the right of a
frontal image.

The ARKit map (:func:`fit_arkit`): each of the 22 jaw and mouth shapes is a geometric measure of the
landmarks relative to the nostrils (jaw drop, lip gap, corner raise, ...; :func:`arkit_measures`),
calibrated by the speaker's own range: 0 at the speaker background's rest shape, 1 at the 99th
percentile of the training frames' tracked landmarks, clipped to 0-1. The map back, weights to
landmarks, is fitted by least squares on 90% of the training utterances (it is also the glTF's
morph targets) and its error measured on the held-back 10%.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vsynth.utils.fileio import atomic_write

SCHEMA = {"name": "vsynth.animation", "version": 1}

# XrFaceTrackingVisemeMETA, in the enum's order (0-14), and the phones (ARPAbet) that show each.
OPENXR_VISEMES: tuple[str, ...] = tuple(f"XR_FACE_TRACKING_VISEME_{v}_META" for v in (
    "SIL", "PP", "FF", "TH", "DD", "KK", "CH", "SS", "NN", "RR", "AA", "E", "IH", "OH", "OU"))
OPENXR_PHONES: dict[str, tuple[str, ...]] = {  # after Oculus' viseme reference (OVRLipSync's 15 visemes)
    "SIL": ("sil", "sp"),
    "PP": ("p", "b", "m"),
    "FF": ("f", "v"),
    "TH": ("th", "dh"),
    "DD": ("t", "d"),
    "KK": ("k", "g", "hh"),
    "CH": ("ch", "jh", "sh", "zh"),
    "SS": ("s", "z"),
    "NN": ("n", "ng", "l"),
    "RR": ("r", "er"),
    "AA": ("aa", "ae", "ah", "ay", "aw"),
    "E": ("eh", "ey"),
    "IH": ("ih", "iy", "y"),
    "OH": ("ao", "ow", "oy"),
    "OU": ("uw", "uh", "w"),
}
OPENXR_SHORT: dict[str, str] = {v.removeprefix("XR_FACE_TRACKING_VISEME_").removesuffix("_META"): v
                                 for v in OPENXR_VISEMES}  # PP -> XR_FACE_TRACKING_VISEME_PP_META
OPENXR_OF_PHONE: dict[str, str] = {p: OPENXR_SHORT[s] for s, ps in OPENXR_PHONES.items() for p in ps}

# The jaw and mouth blend shapes of ARKit (ARFaceAnchor.BlendShapeLocation) that vsynth measures.
ARKIT_MOUTH: tuple[str, ...] = (
    "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight",
    "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight")
# Live Link Face's CSV columns after Timecode and BlendShapeCount, in the app's order.
LIVE_LINK_COLUMNS: tuple[str, ...] = tuple((
    "EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft EyeSquintLeft EyeWideLeft "
    "EyeBlinkRight EyeLookDownRight EyeLookInRight EyeLookOutRight EyeLookUpRight EyeSquintRight EyeWideRight "
    "JawForward JawRight JawLeft JawOpen MouthClose MouthFunnel MouthPucker MouthRight MouthLeft "
    "MouthSmileLeft MouthSmileRight MouthFrownLeft MouthFrownRight MouthDimpleLeft MouthDimpleRight "
    "MouthStretchLeft MouthStretchRight MouthRollLower MouthRollUpper MouthShrugLower MouthShrugUpper "
    "MouthPressLeft MouthPressRight MouthLowerDownLeft MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight "
    "BrowDownLeft BrowDownRight BrowInnerUp BrowOuterUpLeft BrowOuterUpRight CheekPuff CheekSquintLeft "
    "CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut "
    "HeadYaw HeadPitch HeadRoll LeftEyeYaw LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch RightEyeRoll").split())
RHUBARB_PRESTON_BLAIR = {"A": "MBP", "B": "etc", "C": "E", "D": "AI", "E": "O", "F": "U", "G": "FV", "H": "L",
                         "X": "rest"}  # Rhubarb's DatExporter
FORMATS: dict[str, str] = {"openxr": ".json", "arkit": ".csv", "gltf": ".glb", "moho": ".dat", "papagayo": ".pg2",
                           "rhubarb": ".json", "rhubarb-tsv": ".tsv", "json": ".json"}
TARGET_SETS = {"arkit": ARKIT_MOUTH, "openxr": OPENXR_VISEMES}
MAX_FPS = 240.0  # above any display or capture rate an animation tool uses
IOD_M = 0.063  # an adult's inter-ocular distance in metres: the glTF mesh's scale
OPENXR_PRIOR = 0.8  # the OpenXR weights' prior on the viseme of the phone being said (openxr_weights)
HELD_BACK = 10  # every 10th training utterance is held back from the ARKit map's fit


class ExportError(ValueError):
    """An export that cannot be made; the message names the utterance, the format or the name."""


def check_fps(fps: float, fmt: str = "") -> float:
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise ExportError(f"fps must be a number, got {fps!r}") from None
    if not np.isfinite(fps) or fps <= 0 or fps > MAX_FPS:
        raise ExportError(f"fps must be above 0 and at most {MAX_FPS:g}, got {fps:g}")
    if fmt == "moho" and not 24 <= fps <= 100:  # Rhubarb's DatExporter's bounds, for the same reason
        raise ExportError(f"moho: the frame rate must be between 24 and 100 fps (a 100 Hz animation loses "
                          f"mouth shapes below 24 fps), got {fps:g}")
    return fps


def check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; the formats are: {', '.join(FORMATS)}")
    return fmt


def format_of(path: str | os.PathLike) -> str:
    """The format a file name's suffix names (.glb/.gltf gltf, .dat moho, .pg2 papagayo, .tsv
    rhubarb-tsv); other suffixes name none, so the format must be given."""
    suffix = Path(path).suffix.lower()
    by_suffix = {".glb": "gltf", ".gltf": "gltf", ".dat": "moho", ".pg2": "papagayo", ".tsv": "rhubarb-tsv"}
    if suffix not in by_suffix:
        raise ExportError(f"{path}: give the format (--format {'|'.join(FORMATS)}); its suffix names none")
    return by_suffix[suffix]


def check_targets(names, kind: str = "arkit") -> tuple[str, ...]:
    """Target names of one vocabulary (``arkit``: ARKIT_MOUTH, ``openxr``: OPENXR_VISEMES, short
    names such as ``PP`` allowed), in the vocabulary's order; a set's name stands for all of it."""
    vocab = TARGET_SETS[kind]
    if names is None or names == kind:
        return vocab
    if isinstance(names, str):
        names = [n for n in names.split(",") if n.strip()]
    out = []
    for n in names:
        n = n.strip()
        full = OPENXR_SHORT.get(n, n) if kind == "openxr" else n
        if full not in vocab:
            raise ExportError(f"target {n!r} is not one of the {kind} names ({', '.join(vocab)})")
        out.append(full)
    if not out:
        raise ExportError(f"no {kind} targets given")
    return tuple(v for v in vocab if v in out)


def target_kind(targets) -> str:
    """``openxr`` where ``targets`` is that set's name or a list of its names (short or full), else ``arkit``."""
    if targets is None or targets in TARGET_SETS:
        return targets or "arkit"
    names = [n.strip() for n in (targets.split(",") if isinstance(targets, str) else targets) if n.strip()]
    return "openxr" if names and all(n in OPENXR_SHORT or n in OPENXR_VISEMES for n in names) else "arkit"


# -- the ARKit map ---------------------------------------------------------------------------------


def _relative(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, float)
    return p - p[..., 29:34, :].mean(-2, keepdims=True)


def arkit_measures(points: np.ndarray, neutral: np.ndarray, unit: float) -> dict[str, np.ndarray]:
    """The raw geometric measures (in ``unit`` lengths, >= 0, 0 at rest) of (T, 34, 2) landmarks in
    image pixels (y down), each relative to the nostrils' centre and to ``neutral``'s value: the
    names of ARKIT_MOUTH, and ``lipsApart`` and ``rounding``, from which mouthClose, mouthFunnel and
    mouthPucker are made once calibrated (:func:`arkit_weights`). Indices are vsynth.landmarks'
    (dlib 48-67 lips, 4-12 jaw, 31-35 nostrils); the face's left is the image's right."""
    r, r0 = _relative(points), _relative(neutral)
    d = (r - r0) / unit
    pos = lambda x: np.maximum(x, 0.0)  # noqa: E731

    def rel(a, b):  # the change of a vertical distance y_a - y_b from rest
        return ((r[:, a, 1] - r[:, b, 1]) - (r0[a, 1] - r0[b, 1])) / unit

    jaw = d[:, 24, 1]  # the chin (dlib 8) drops
    centre = 0.5 * (d[:, 0, 0] + d[:, 6, 0])
    width = ((r[:, 6, 0] - r[:, 0, 0]) - (r0[6, 0] - r0[0, 0])) / unit
    return {
        "jawOpen": pos(jaw),
        "lipsApart": pos(rel(18, 14)),  # the inner lips' gap at the middle (dlib 66 - 62)
        "rounding": pos(-width),  # corners drawn in
        "mouthLeft": pos(centre), "mouthRight": pos(-centre),
        "mouthSmileLeft": pos(-d[:, 6, 1]), "mouthSmileRight": pos(-d[:, 0, 1]),  # corners (dlib 54, 48) up
        "mouthFrownLeft": pos(d[:, 6, 1]), "mouthFrownRight": pos(d[:, 0, 1]),
        "mouthStretchLeft": pos(d[:, 6, 0]), "mouthStretchRight": pos(-d[:, 0, 0]),  # corners outward
        "mouthRollLower": pos(-rel(9, 18)),  # the lower lip's visible height (dlib 57 - 66) shrinks
        "mouthRollUpper": pos(-rel(14, 3)),  # the upper lip's (dlib 62 - 51)
        "mouthShrugLower": pos(-(d[:, 9, 1] - 0.5 * jaw)),  # the lower lip up, beyond the jaw's share
        "mouthShrugUpper": pos(-d[:, 3, 1]),  # the upper lip's middle up
        "mouthPressLeft": pos(-rel(8, 4)),  # the lips' outer height at the side (dlib 56 - 52) pressed
        "mouthPressRight": pos(-rel(10, 2)),  # (dlib 58 - 50)
        "mouthLowerDownLeft": pos(d[:, 8, 1] - 0.5 * jaw), "mouthLowerDownRight": pos(d[:, 10, 1] - 0.5 * jaw),
        "mouthUpperUpLeft": pos(-d[:, 4, 1]), "mouthUpperUpRight": pos(-d[:, 2, 1]),
    }


def arkit_weights(points: np.ndarray, model: dict) -> np.ndarray:
    """(T, 22) weights 0-1 over ARKIT_MOUTH of (T, 34, 2) landmarks, by the calibrated measures of
    ``model`` (:func:`fit_arkit`). mouthClose is the jaw open with the lips shut (jawOpen less the
    lips' gap), mouthFunnel rounding with the lips apart, mouthPucker rounding with them together."""
    m = arkit_measures(points, np.asarray(model["neutral"], float), float(model["unit_px"]))
    c = {k: np.clip(m[k] / s, 0.0, 1.0) for k, s in model["scale"].items()}
    lips, rnd = c.pop("lipsApart"), c.pop("rounding")
    c["mouthClose"] = np.clip(c["jawOpen"] - lips, 0.0, 1.0)
    c["mouthFunnel"] = rnd * lips
    c["mouthPucker"] = rnd * (1.0 - lips)
    return np.stack([c[k] for k in ARKIT_MOUTH], 1)


def arkit_points(weights: np.ndarray, model: dict) -> np.ndarray:
    """The (T, 34, 2) landmarks (px) the fitted map gives for (T, 22) weights: the rest shape, the
    fitted offset and each shape's displacement (a morph target) times its weight."""
    w = np.asarray(weights, float)
    disp = np.asarray(model["bias"], float) + w @ np.asarray(model["targets"], float).reshape(len(ARKIT_MOUTH), -1)
    return np.asarray(model["neutral"], float) + disp.reshape(len(w), 34, 2)


def fit_arkit(points: list[np.ndarray], neutral: np.ndarray, unit: float, percentile: float = 99.0) -> dict:
    """The ARKit map of a speaker: ``points``, the tracked (T, 34, 2) landmarks of each training
    utterance; every HELD_BACK-th is held back. Calibration (0 at ``neutral``, 1 at the measures'
    ``percentile`` on the fitted utterances), the map back by least squares (one displacement a
    shape and an offset), and its error on the held-back frames: the mean over frames and the 29
    lip and jaw points of the distance between the tracked landmarks and those the weights give
    back, in ``unit`` (IOD) and px."""
    if len(points) < 2:
        raise ExportError(f"the ARKit map needs at least 2 training utterances, got {len(points)}")
    fit = [p for i, p in enumerate(points) if i % HELD_BACK != HELD_BACK - 1]
    held = [p for i, p in enumerate(points) if i % HELD_BACK == HELD_BACK - 1]
    train = np.concatenate(fit)
    neutral = np.asarray(neutral, float)
    raw = arkit_measures(train, neutral, unit)
    scale = {k: float(max(np.percentile(v, percentile), 1e-3)) for k, v in raw.items()}
    model = {"neutral": neutral.tolist(), "unit_px": float(unit), "scale": scale, "percentile": percentile}
    w = arkit_weights(train, model)
    a = np.c_[w, np.ones(len(w))]
    target = (train - neutral).reshape(len(train), -1)
    coef, *_ = np.linalg.lstsq(a, target, rcond=None)
    model["targets"] = coef[:-1].reshape(len(ARKIT_MOUTH), 34, 2).round(4).tolist()
    model["bias"] = coef[-1].round(4).tolist()

    def error(ps):
        x = np.concatenate(ps)
        back = arkit_points(arkit_weights(x, model), model)
        e = np.linalg.norm(back[:, :29] - x[:, :29], axis=-1).mean(1)  # per frame, over the lip and jaw points
        still = np.linalg.norm(x[:, :29] - neutral[:29], axis=-1).mean(1)
        return {"frames": int(len(x)), "mean_px": float(e.mean()), "mean_iod": float(e.mean() / unit),
                "p95_iod": float(np.percentile(e, 95) / unit), "rest_shape_iod": float(still.mean() / unit)}

    model["error"] = {"fitted": error(fit), "held_back": error(held) if held else None,
                      "held_back_utterances": len(held)}
    return model


def mouth_model(utterances: list, neutral: np.ndarray, unit: float, rate: float) -> dict:
    """The mouth model of a speaker's training set (stage 13's mouth_shapes.json): ``utterances``,
    (tracked landmarks (T, 34, 2) at ``rate``, aligned phones) each. Rhubarb's mouth shapes and
    OpenXR's visemes as prototypes at the phones' centres (:func:`vsynth.animation.build_prototypes`),
    and the ARKit map (:func:`fit_arkit`, on every other frame), with the rest shape and unit."""
    from vsynth.animation import RHUBARB, build_prototypes

    shape_of = {p: s for s, ps in RHUBARB.items() for p in ps}
    picked: dict[str, list[np.ndarray]] = {}
    picked_xr: dict[str, list[np.ndarray]] = {}
    tracks = []
    for points, phones in utterances:
        points = np.asarray(points, float)
        tracks.append(points[::2])
        for seg in phones:
            k = int(np.floor(0.5 * (seg.start + seg.end) * rate))  # as vsynth.aam.articulation
            if 0 <= k < len(points):
                if seg.symbol in shape_of:
                    picked.setdefault(shape_of[seg.symbol], []).append(points[k])
                if seg.symbol in OPENXR_OF_PHONE:
                    picked_xr.setdefault(OPENXR_OF_PHONE[seg.symbol], []).append(points[k])
    model = build_prototypes(picked)
    model["neutral"] = np.asarray(neutral, float).round(3).tolist()
    model["unit_px"] = float(unit)
    model["openxr"] = build_prototypes(picked_xr, {OPENXR_SHORT[s]: ps for s, ps in OPENXR_PHONES.items()},
                                       "openxr")
    model["openxr"]["prior"] = OPENXR_PRIOR
    model["arkit"] = fit_arkit(tracks, neutral, unit)
    return model


# -- OpenXR visemes --------------------------------------------------------------------------------


def openxr_weights(points: np.ndarray, times: np.ndarray, phones, model: dict, crossfade: float = 0.04) -> np.ndarray:
    """(T, 15) weights over OPENXR_VISEMES (rows sum to 1) at ``times`` (s): the Gaussian classifier
    of the landmarks (:func:`vsynth.animation.viseme_weights`, prototypes at the training phones'
    centres) times a prior from the phones being said: ``model["prior"]`` on the phone's viseme
    (linearly cross-faded over ``crossfade`` s about each boundary), the rest spread evenly. The
    phones settle what the lips cannot show (DD, KK, NN and SS look alike); the lips, how the
    coarticulated mouth looks."""
    from vsynth.animation import viseme_weights

    like = viseme_weights(points, model)  # (T, 15) in the model's order, which is OPENXR_VISEMES'
    if not phones:  # an animation from the sound itself (no phones): the lips alone
        return like / np.maximum(like.sum(1, keepdims=True), 1e-12)
    track = phone_track(times, phones, crossfade)
    p = float(model.get("prior", OPENXR_PRIOR))
    prior = p * track + (1 - p) * (1 - track) / (len(OPENXR_VISEMES) - 1)
    w = like * prior
    return w / np.maximum(w.sum(1, keepdims=True), 1e-12)


def phone_track(times: np.ndarray, phones, crossfade: float = 0.04) -> np.ndarray:
    """(T, 15) one-hot OpenXR viseme of the phone at each time, cross-faded linearly over
    ``crossfade`` s about each phone boundary; silence outside the phones."""
    t = np.asarray(times, float)
    out = np.zeros((len(t), len(OPENXR_VISEMES)))
    if not phones:
        out[:, 0] = 1.0
        return out
    starts = np.array([p.start for p in phones])
    ids = np.array([OPENXR_VISEMES.index(OPENXR_OF_PHONE.get(p.symbol, OPENXR_VISEMES[0])) for p in phones])
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(phones) - 1)
    cur = np.where((t >= phones[0].start) & (t < phones[-1].end), ids[k], 0)
    out[np.arange(len(t)), cur] = 1.0
    if crossfade > 0:
        half = crossfade / 2
        for j in range(1, len(phones)):
            b = phones[j].start
            near = np.abs(t - b) < half
            if not near.any() or ids[j] == ids[j - 1]:
                continue
            a = (t[near] - (b - half)) / crossfade  # 0 -> 1 across the boundary
            rows = np.flatnonzero(near)
            out[rows] = 0.0
            out[rows, ids[j - 1]] += 1 - a
            out[rows, ids[j]] += a
    return out


# -- the exported animation ------------------------------------------------------------------------


@dataclass
class Track:
    """One utterance ready to export: at ``fps``, frame m shows the time m / fps (the first frame at
    0, the last at or before ``duration``), as animation tools key frames."""

    utt: str
    fps: float
    duration: float
    times: np.ndarray  # (T,) s
    landmarks: np.ndarray  # (T, 34, 2) px of the speaker background
    arkit: np.ndarray | None  # (T, 22)
    openxr: np.ndarray | None  # (T, 15)
    cues: list[dict]  # Rhubarb cues on its 100 Hz grid: {start, end, shape}
    phones: list  # Segments
    words: list
    text: list[str]
    mouth: dict  # the mouth model: rest shape, unit, ARKit map
    sound_file: str = ""
    doc: dict = field(default_factory=dict)  # vsynth's own document (format json)


def frame_times(duration: float, fps: float) -> np.ndarray:
    n = int(np.floor(duration * fps + 1e-9)) + 1
    return np.arange(n) / fps


def sample(stream: np.ndarray, rate: float, times: np.ndarray) -> np.ndarray:
    """A (K, ...) stream at ``rate`` (frame k stands for (k + 0.5) / rate) at ``times``, by the cubic
    spline of the animation curves, held at its ends."""
    from vsynth.aam.track import not_a_knot_spline

    x = np.asarray(stream, float)
    if len(x) == 1:
        return np.repeat(x, len(times), 0)
    t_in = (np.arange(len(x)) + 0.5) / rate
    t = np.clip(times, t_in[0], t_in[-1])
    return not_a_knot_spline(t_in, x.reshape(len(x), -1), t).reshape((len(t),) + x.shape[1:])


PHONE_FORMATS = ("moho", "papagayo")  # the formats of timed words and phonemes


def export(track: Track, fmt: str, path: str | os.PathLike, weight_scale: float = 1.0, targets=None,
           preston_blair: bool = False) -> Path:
    """Writes ``track`` as ``fmt`` to ``path`` (atomically)."""
    check_format(fmt)
    check_fps(track.fps, fmt)
    if len(track.times) == 0 or track.duration <= 0:
        raise ExportError(f"utterance {track.utt}: an empty animation (no frames) cannot be exported")
    if not track.phones and fmt in PHONE_FORMATS:
        raise ExportError(f"utterance {track.utt}: {fmt} holds timed words and phonemes, and this animation has "
                          "none (made from the sound itself, the acoustic model): export openxr, arkit, gltf, "
                          "rhubarb or json, or animate with the transcript or with recognition")
    if weight_scale <= 0 or not np.isfinite(weight_scale):
        raise ExportError(f"weight_scale must be positive, got {weight_scale}")
    if fmt == "gltf" and weight_scale != 1:
        raise ExportError("gltf: morph weights are 0-1 by the spec (glTF importers scale them); no weight_scale")
    path = Path(path)
    writer = {"openxr": _openxr, "arkit": _arkit, "gltf": _gltf, "moho": _moho, "papagayo": _papagayo,
              "rhubarb": _rhubarb_json, "rhubarb-tsv": _rhubarb_tsv, "json": _json}[fmt]
    data = writer(track, path, weight_scale=weight_scale, targets=targets, preston_blair=preston_blair)
    with atomic_write(path, "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)
    return path


def _need(track: Track, what: str, fmt: str):
    x = getattr(track, what)
    if x is None:
        raise ExportError(f"{fmt}: the model has no {what} map (its mouth shapes predate the exports: rerun "
                          "stage 13 and export the package again)")
    return x


def _openxr(track: Track, path: Path, weight_scale=1.0, targets=None, **_) -> str:
    w = _need(track, "openxr", "openxr") * weight_scale
    names = check_targets(targets, "openxr")
    cols = [OPENXR_VISEMES.index(n) for n in names]
    if path.suffix == ".csv":
        buf = io.StringIO()
        out = csv.writer(buf, lineterminator="\n")
        out.writerow(["frame", "time"] + list(names))
        for m, t in enumerate(track.times):
            out.writerow([m, f"{t:.4f}"] + [f"{w[m, c]:.5f}" for c in cols])
        return buf.getvalue()
    doc = {"format": "openxr-visemes", "extension": "XR_META_face_tracking_visemes",
           "enum": "XrFaceTrackingVisemeMETA", "utterance": track.utt, "fps": track.fps,
           "weight_range": [0, weight_scale], "visemes": list(names), "time": np.round(track.times, 5).tolist(),
           "weights": np.round(w[:, cols], 5).tolist()}
    return json.dumps(doc)


def timecode(m: int, fps: float) -> str:
    """Live Link Face's ``HH:MM:SS:FF.mmm`` of frame m at ``fps``: the frame within its second, and
    the fraction of a frame (0 for a frame on the grid of a whole-number rate)."""
    t = m / fps
    whole = int(np.floor(t + 1e-9))
    frames = (t - whole) * round(fps)
    ff = int(np.floor(frames + 1e-9))
    sub = int(round((frames - ff) * 1000)) % 1000
    return f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}:{ff:02d}.{sub:03d}"


def _arkit(track: Track, path: Path, weight_scale=1.0, **_) -> str:
    w = _need(track, "arkit", "arkit") * weight_scale
    col = {n[0].upper() + n[1:]: i for i, n in enumerate(ARKIT_MOUTH)}
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["Timecode", "BlendShapeCount"] + list(LIVE_LINK_COLUMNS))
    for m in range(len(track.times)):
        row = [timecode(m, track.fps), len(LIVE_LINK_COLUMNS)]
        row += [f"{w[m, col[c]]:.8f}" if c in col else "0" for c in LIVE_LINK_COLUMNS]
        out.writerow(row)
    return buf.getvalue()


def _moho(track: Track, path: Path, preston_blair=False, **_) -> str:
    """Rhubarb's DatExporter: frame numbers 1 + floor(fps * start), a cue whose frame repeats the last
    written one skipped, then the rest shape at the end's frame (one later if it repeats)."""
    name = (lambda s: RHUBARB_PRESTON_BLAIR[s]) if preston_blair else (lambda s: s)
    lines, last = ["MohoSwitch1"], 0
    frame = lambda t: 1 + int(track.fps * t + 1e-9)  # noqa: E731
    for c in track.cues:
        k = frame(c["start"])
        if k == last:
            continue
        lines.append(f"{k} {name(c['shape'])}")
        last = k
    k = frame(track.cues[-1]["end"])
    if k == last:
        k += 1
    lines.append(f"{k} {name('X')}")
    return "\n".join(lines) + "\n"


def _rhubarb_json(track: Track, path: Path, **_) -> str:
    """Rhubarb's JsonExporter, its layout and number formatting to the byte."""
    def esc(text: str) -> str:  # its escapeJsonString: UTF-16 code units, non-ASCII as \\uXXXX
        b = text.encode("utf-16-le")
        special = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\f": "\\f", "\n": "\\n", "\r": "\\r", "\t": "\\t"}
        out = []
        for c in struct.unpack(f"<{len(b) // 2}H", b):
            ch = chr(c)
            out.append(special[ch] if ch in special else f"\\u{c:04x}" if c < 0x20 or c >= 0x80 else ch)
        return "".join(out)

    end = track.cues[-1]["end"]
    cues = ",\n".join(f'    {{ "start": {c["start"]:.2f}, "end": {c["end"]:.2f}, "value": "{c["shape"]}" }}'
                      for c in track.cues)
    return ('{\n  "metadata": {\n'
            f'    "soundFile": "{esc(track.sound_file)}",\n'
            f'    "duration": {end:.2f}\n'
            '  },\n  "mouthCues": [\n' + cues + "\n  ]\n}\n")


def _rhubarb_tsv(track: Track, path: Path, **_) -> str:
    lines = [f"{c['start']:.2f}\t{c['shape']}" for c in track.cues]
    lines.append(f"{track.cues[-1]['end']:.2f}\tX")
    return "\n".join(lines) + "\n"


def phrases(phones, words) -> list[list]:
    """The words grouped into phrases at the pauses between them (sp or sil phones)."""
    pauses = [(p.start, p.end) for p in phones if p.symbol in ("sp", "sil")]
    out: list[list] = []
    for w in words:
        if w.symbol in ("sp", "sil"):
            continue
        if out and not any(out[-1][-1].end - 1e-6 <= a and b <= w.start + 1e-6 for a, b in pauses):
            out[-1].append(w)
        else:
            out.append([w])
    return out


def _papagayo(track: Track, path: Path, **_) -> str:
    """A Papagayo-NG project (LipsyncDoc.copy_to_dict's ``version`` 2), phoneme set CMU_39."""
    fps = track.fps
    if abs(fps - round(fps)) > 1e-9:
        raise ExportError(f"papagayo: Papagayo-NG keeps a whole number of frames a second, got {fps:g}")
    fps = int(round(fps))
    frame = lambda t: int(round(t * fps))  # noqa: E731
    list_phrases, used = [], []
    for i, group in enumerate(phrases(track.phones, track.words)):
        words = []
        for j, w in enumerate(group):
            inside = [p for p in track.phones if p.symbol not in ("sp", "sil")
                      and p.start >= w.start - 1e-6 and p.end <= w.end + 1e-6]
            phs = []
            for k, p in enumerate(inside):
                name = p.symbol.upper()
                phs.append({"id": k, "text": name, "frame": frame(p.start), "tags": []})
                if name not in used:
                    used.append(name)
            words.append({"id": j, "text": w.symbol, "start_frame": frame(w.start),
                          "end_frame": max(frame(w.end) - 1, frame(w.start)), "tags": [], "phonemes": phs})
        list_phrases.append({"id": i, "text": " ".join(w.symbol for w in group), "start_frame": words[0]["start_frame"],
                             "end_frame": words[-1]["end_frame"], "tags": [], "words": words})
    n = sum(len(p["words"]) for p in list_phrases) + sum(len(w["phonemes"]) for p in list_phrases for w in p["words"])
    voice = {"name": "vsynth", "start_frame": list_phrases[0]["start_frame"] if list_phrases else 0,
             "end_frame": list_phrases[-1]["end_frame"] if list_phrases else 1, "text": " ".join(track.text),
             "num_children": n + len(list_phrases), "phrases": list_phrases, "used_phonemes": used}
    doc = {"version": 2, "sound_path": track.sound_file, "fps": fps,
           "sound_duration": int(np.ceil(track.duration * fps - 1e-9)), "num_voices": 1, "phoneme_set": "CMU_39",
           "voices": [voice]}
    return json.dumps(doc, indent=True)


def _json(track: Track, path: Path, **_) -> str:
    return json.dumps(track.doc)


# -- glTF 2.0 --------------------------------------------------------------------------------------


def mouth_mesh(neutral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lips, skin): (F, 3) triangles over the 34 landmarks at rest, a Delaunay triangulation less
    the triangles inside the inner lips (the mouth opening), wound counter-clockwise as seen from the
    front; the lips' triangles have every corner on the lips (points 0-19), the skin's the rest."""
    from matplotlib.path import Path as Polygon
    from matplotlib.tri import Triangulation

    p = np.asarray(neutral, float) * [1, -1]  # y up
    tri = Triangulation(p[:, 0], p[:, 1]).triangles
    inner = Polygon(p[12:20])
    lips, skin = [], []
    for t in tri:
        if set(t) <= set(range(12, 20)) or inner.contains_point(p[t].mean(0)):
            continue
        a, b, c = p[t]
        if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0:
            t = t[[0, 2, 1]]
        (lips if max(t) < 20 else skin).append(t)
    return np.array(lips, dtype=np.uint16).reshape(-1, 3), np.array(skin, dtype=np.uint16).reshape(-1, 3)


def gltf_document(track: Track, targets=None) -> tuple[dict, bytes]:
    """The glTF 2.0 JSON and its binary buffer: the mouth mesh in metres (the speaker's IOD taken as
    IOD_M, x right, y up, z toward the viewer, centred on the nostrils at rest), one morph target a
    name of ``targets`` (ARKit's by default: the fitted map's displacements), and the animation of
    the mesh node's weights at the track's frames (LINEAR)."""
    mouth = track.mouth
    kind = target_kind(targets)
    names = check_targets(targets, kind)
    neutral = np.asarray(mouth["neutral"], float)
    unit = float(mouth["unit_px"])
    scale = IOD_M / unit
    origin = neutral[29:34].mean(0)

    def to3d(px):
        x = (np.asarray(px, float) - origin) * scale
        return np.c_[x[:, 0], -x[:, 1], np.zeros(len(x))].astype(np.float32)

    if kind == "arkit":
        _need(track, "arkit", "gltf")
        arkit = mouth["arkit"]
        base = neutral + np.asarray(arkit["bias"], float).reshape(34, 2)
        disp = {n: np.asarray(arkit["targets"][ARKIT_MOUTH.index(n)], float) for n in names}
        weights = track.arkit[:, [ARKIT_MOUTH.index(n) for n in names]]
    else:
        _need(track, "openxr", "gltf")
        protos = mouth["openxr"]["shapes"]
        base = neutral
        disp = {n: np.asarray(protos[n]["points"], float) - neutral if n in protos else np.zeros((34, 2))
                for n in names}
        weights = track.openxr[:, [OPENXR_VISEMES.index(n) for n in names]]
    positions = to3d(base)
    lips, skin = mouth_mesh(neutral)
    morphs = [(to3d(base + d) - positions).astype(np.float32) for d in disp.values()]
    times = track.times.astype(np.float32)
    w = np.clip(weights, 0, 1).astype(np.float32)

    blob = bytearray()
    views, accessors = [], []

    def add(arr: np.ndarray, component: int, kind_: str, target: int | None = None, minmax: bool = False):
        while len(blob) % 4:
            blob.append(0)
        data = arr.tobytes()
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        blob.extend(data)
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": int(arr.shape[0]), "type": kind_}
        if minmax:
            flat = arr.reshape(arr.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(0)]
            acc["max"] = [float(v) for v in flat.max(0)]
        accessors.append(acc)
        return len(accessors) - 1

    FLOAT, USHORT, ARRAY, ELEMENTS = 5126, 5123, 34962, 34963
    pos = add(positions, FLOAT, "VEC3", ARRAY, minmax=True)
    idx = [add(t.reshape(-1), USHORT, "SCALAR", ELEMENTS) for t in (lips, skin)]
    target_acc = [add(m, FLOAT, "VEC3", ARRAY, minmax=True) for m in morphs]
    t_acc = add(times, FLOAT, "SCALAR", minmax=True)
    w_acc = add(w.reshape(-1), FLOAT, "SCALAR")
    doc = {
        "asset": {"version": "2.0", "generator": "vsynth (vsynth.exports)",
                  "extras": {"utterance": track.utt, "fps": track.fps, "targets": kind}},
        "scene": 0,
        "scenes": [{"name": track.utt, "nodes": [0]}],
        "nodes": [{"name": "mouth", "mesh": 0}],
        "meshes": [{"name": "mouth", "primitives": [{"attributes": {"POSITION": pos}, "indices": i, "material": m,
                                                      "mode": 4, "targets": [{"POSITION": a} for a in target_acc]}
                                                     for m, i in enumerate(idx)],
                    "weights": [0.0] * len(names), "extras": {"targetNames": list(names)}}],
        "materials": [{"name": "lips", "pbrMetallicRoughness": {"baseColorFactor": [0.55, 0.16, 0.2, 1.0],
                                                                "metallicFactor": 0.0, "roughnessFactor": 0.6},
                       "doubleSided": True},
                      {"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1.0],
                                                                "metallicFactor": 0.0, "roughnessFactor": 0.8},
                       "doubleSided": True}],
        "animations": [{"name": track.utt, "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "LINEAR"}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    return doc, bytes(blob)


def _gltf(track: Track, path: Path, targets=None, **_) -> bytes | str:
    doc, blob = gltf_document(track, targets)
    if path.suffix == ".gltf":
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        return json.dumps(doc)
    while len(blob) % 4:
        blob += b"\0"
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def make_track(utt: str, aam: np.ndarray, rate: float, fps: float, to_points, mouth: dict, phones, words,
               text=None, sound_file: str = "", min_cue: float = 0.06, doc: dict | None = None) -> Track:
    """The :class:`Track` of an AAM trajectory (K, dim) at ``rate``: landmarks sampled at the frames
    of ``fps``, the ARKit and OpenXR weights where ``mouth`` (a mouth-shapes document of stage 13,
    with ``neutral`` and ``unit_px``) has their models, and Rhubarb cues from the landmarks at
    Rhubarb's 100 Hz."""
    from vsynth.animation import SHAPES, cues, resample, viseme_weights

    fps = check_fps(fps)
    aam = np.asarray(aam, float)
    if aam.ndim != 2 or len(aam) == 0:
        raise ExportError(f"utterance {utt}: an empty animation (no AAM frames) cannot be exported")
    duration = len(aam) / rate
    times = frame_times(duration, fps)
    points = to_points(sample(aam, rate, times))
    arkit = arkit_weights(points, mouth["arkit"]) if "arkit" in mouth else None
    openxr = openxr_weights(points, times, phones, mouth["openxr"]) if "openxr" in mouth else None
    w100 = viseme_weights(to_points(resample(aam, rate, 100.0)), mouth)
    shapes = [SHAPES[i] for i in w100.argmax(1)]
    return Track(utt, fps, duration, times, points, arkit, openxr, cues(shapes, 100.0, min_cue), list(phones),
                 list(words), list(text) if text is not None else [w.symbol for w in words if w.symbol not in
                                                                     ("sil", "sp")], mouth, sound_file, doc or {})

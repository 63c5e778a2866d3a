"""How good is the AAM: tracking accuracy against dlib, and the reconstruction ceiling (the tracked
AAM vectors rendered back into the real frames and compared with them in the mouth region)."""

from __future__ import annotations

import glob
import os

import numpy as np

from vsynth.aam.articulation import PHONE_CLASSES, aperture_width, phone_centres, summarise
from vsynth.aam.detect import inter_ocular, landmarks68, to34
from vsynth.aam.model import AAM
from vsynth.aam.render import Renderer, caption
from vsynth.media import read_video, video_frame_rate, write_png


def load_track(track_dir: str | os.PathLike, utt: str) -> dict:
    """The video-rate track of an utterance, as cached by the tracking jobs."""
    hits = sorted(glob.glob(os.path.join(str(track_dir), "job.*", "utt", f"{utt}.npz")))
    if not hits:
        raise FileNotFoundError(f"{track_dir}: no track for utterance {utt}")
    with np.load(hits[0]) as z:
        return {k: z[k] for k in z.files}


def tracking_accuracy(videos: dict[str, str], track_dir, every: int = 5) -> dict:
    """Mean point-to-point error of the tracked 34 points against dlib's, over every ``every``-th
    frame, normalised by dlib's inter-ocular distance; also per landmark group."""

    errors, groups = [], []
    reinits = lost = 0
    for utt, path in sorted(videos.items()):
        track = load_track(track_dir, utt)
        reinits += int(track["reinits"])
        lost += int(track.get("lost", 0))
        frames = read_video(path)
        for k in range(0, len(frames), every):
            pts = landmarks68(frames[k])
            if pts is None:
                continue
            d = np.linalg.norm(track["landmarks"][k] - to34(pts), axis=1) / inter_ocular(pts)
            errors.append(d.mean())
            groups.append([d[0:12].mean(), d[12:20].mean(), d[20:29].mean(), d[29:34].mean()])
    errors, groups = np.array(errors), np.array(groups)
    return {
        "frames": int(len(errors)),
        "utterances": len(videos),
        "mean_error_iod": float(errors.mean()),
        "median_error_iod": float(np.median(errors)),
        "p95_error_iod": float(np.percentile(errors, 95)),
        "outer_lip": float(groups[:, 0].mean()),
        "inner_lip": float(groups[:, 1].mean()),
        "jaw": float(groups[:, 2].mean()),
        "nostrils": float(groups[:, 3].mean()),
        "reinits": reinits,
        "lost_frames": lost,
    }


def tracked_articulation(videos: dict[str, str], track_dir, phones: dict) -> dict:
    """Articulation (:mod:`vsynth.aam.articulation`) of the tracked points and of dlib's on the same
    video frames, the centre frames of the open vowels, rounded vowels and bilabials; frames where
    dlib finds no face are left out of both."""

    got = {src: ({n: [] for n in PHONE_CLASSES}, {n: [] for n in PHONE_CLASSES}) for src in ("tracked", "dlib")}
    for utt, path in sorted(videos.items()):
        if utt not in phones:
            continue
        track = load_track(track_dir, utt)
        frames = read_video(path)
        centres = phone_centres(phones[utt], video_frame_rate(path), min(len(frames), len(track["landmarks"])))
        for name, ks in centres.items():
            for k in ks:
                pts = landmarks68(frames[k])
                if pts is None:
                    continue
                for src, points in (("tracked", track["landmarks"][k]), ("dlib", to34(pts))):
                    a, w = aperture_width(points)
                    got[src][0][name].append(float(a))
                    got[src][1][name].append(float(w))
    return {src: summarise(*lists) for src, lists in got.items()}


def mouth_box(landmarks: np.ndarray, shape_hw: tuple[int, int], pad: int = 6) -> tuple[slice, slice]:
    lo = np.floor(landmarks[0:20].min(0)).astype(int) - pad
    hi = np.ceil(landmarks[0:20].max(0)).astype(int) + pad
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [shape_hw[1], shape_hw[0]])
    return slice(lo[1], hi[1]), slice(lo[0], hi[0])


def ciede2000(bgr_a: np.ndarray, bgr_b: np.ndarray) -> float:
    import colour

    def lab(bgr):
        rgb = bgr[..., ::-1].astype(np.float64) / 255.0
        return colour.XYZ_to_Lab(colour.sRGB_to_XYZ(rgb))

    return float(np.mean(colour.delta_E(lab(bgr_a), lab(bgr_b), method="CIE 2000")))


def reconstruction(model: AAM, videos: dict[str, str], track_dir, every: int = 1) -> tuple[dict, list]:
    """PSNR (dB), SSIM and mean CIEDE2000 between real frames and the tracked AAM vectors rendered
    into them, in the mouth region (the lips' box plus 6 pixels). Returns (figures, example pairs).
    A model with photometric normalisation renders each frame under that frame's tracked gain and
    bias: the ceiling is of the AAM vector and the frame's lighting (two numbers per channel)."""
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    renderer = Renderer(model)
    psnr, ssim, de = [], [], []
    examples = []
    for utt, path in sorted(videos.items()):
        track = load_track(track_dir, utt)
        frames = read_video(path)
        for k in range(0, len(frames), every):
            lighting = track["photometric"][k] if model.photometric != "none" else None
            rendered = renderer.paint(track["features"][k], track["pose"][k], frames[k], lighting)
            ys, xs = mouth_box(track["landmarks"][k], frames[k].shape[:2])
            real, synth = frames[k][ys, xs], rendered[ys, xs]
            psnr.append(peak_signal_noise_ratio(real, synth, data_range=255))
            ssim.append(structural_similarity(real, synth, channel_axis=2, data_range=255))
            de.append(ciede2000(real, synth))
            if len(examples) < 6 and k == len(frames) // 2:
                examples.append((utt, k, frames[k], rendered))
    return {
        "frames": len(psnr),
        "psnr_db": float(np.mean(psnr)),
        "ssim": float(np.mean(ssim)),
        "ciede2000": float(np.mean(de)),
        "psnr_db_std": float(np.std(psnr)),
        "ssim_std": float(np.std(ssim)),
        "ciede2000_std": float(np.std(de)),
    }, examples


def write_strip(examples: list, png: str | os.PathLike) -> None:
    """A PNG strip: for each example, the real frame's lower face above its reconstruction."""

    tiles = []
    for utt, k, real, synth in examples:
        h = real.shape[0]
        crop = slice(h // 3, h)
        tiles.append(np.vstack([caption(real[crop], f"{utt} #{k} real"), caption(synth[crop], "AAM reconstruction")]))
    write_png(png, np.hstack(tiles))

"""The embedded synthetic talking-face corpus: plan (sentences, timings), render (video, truth).

Layout of a corpus dir::

    config.yaml                      resolved settings (the corpus is a function of these)
    text, phones.ctm, words.ctm      transcripts and exact phone/word timings (41-symbol set)
    {train,dev,test}.list            the split
    video/<utt>.mp4                  360x288 H.264 video at the configured frame rate
    landmarks/<utt>.npy              (frames, 34, 2) float32 image coordinates of every frame
    articulation/<utt>.npy           (frames, 5) float32 articulatory parameters of every frame
    pts/<utt>_<frame>.pts            iBUG .pts annotations of a few frames per utterance

Every file is a deterministic function of config.yaml: one seed for the plan, and a per-utterance
seed (seed, utterance index) for rendering, so any split of the rendering over jobs gives the same
bytes.
"""

from __future__ import annotations

import math
import os
import random
import shutil
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np
import yaml

from vsynth.data.ctm import Segment, read_ctm, write_ctm
from vsynth.landmarks import write_pts
from vsynth.synthetic.articulation import articulate
from vsynth.synthetic.face import FaceRenderer, apply_similarity, landmarks_from_parameters, similarity_matrix
from vsynth.synthetic.text import (
    DEFAULT_SLOTS,
    DEFAULT_TEMPLATES,
    Lexicon,
    SyntheticConfigError,
    Utterance,
    assign_durations,
    make_sentences,
)
from vsynth.utils.config import load_dataclass
from vsynth.utils.fileio import atomic_path, atomic_write, read_dict, write_table

SPEAKER = "synth"


@dataclass
class SyntheticConfig:

    RANGES = {  # the rest is checked by validate()
        "seed": "[0, inf)", "duration_jitter": "[0, inf)", "head_translation_px": "[0, inf)",
        "head_rotation_deg": "[0, inf)", "head_scale": "[0, 1)", "lighting_drift": "[0, 1)",
        "sensor_noise": "[0, inf)", "crf": "[0, 51]",
    }
    num_utts: int = 300
    seed: int = 1
    frame_rate: float = 25.0  # video frames per second
    pause_probability: float = 0.5  # chance of a pause at a template's phrase break
    duration_jitter: float = 0.2  # sigma of the log-normal duration jitter
    head_translation_px: float = 3.0
    head_rotation_deg: float = 1.5
    head_scale: float = 0.015
    lighting_drift: float = 0.05  # relative amplitude of the slow brightness drift
    sensor_noise: float = 2.5  # grey levels (std) of Gaussian sensor noise
    annotated_frames_per_utt: int = 3
    test_fraction: float = 0.1
    dev_fraction: float = 0.1
    crf: int = 18
    slots: dict[str, list[str]] = field(default_factory=lambda: {k: list(v) for k, v in DEFAULT_SLOTS.items()})
    templates: list[list[str]] = field(default_factory=lambda: [list(t) for t in DEFAULT_TEMPLATES])

    def validate(self) -> None:
        if not isinstance(self.num_utts, int) or self.num_utts < 1:
            raise SyntheticConfigError(f"num_utts must be a positive integer, got {self.num_utts!r}")
        if not (isinstance(self.frame_rate, (int, float)) and self.frame_rate > 0 and math.isfinite(self.frame_rate)):
            raise SyntheticConfigError(
                f"frame_rate must be a positive number of frames per second, got {self.frame_rate!r}"
            )
        for name in ("test_fraction", "dev_fraction", "pause_probability"):
            v = getattr(self, name)
            if not 0 <= v < 1:
                raise SyntheticConfigError(f"{name} must be in [0, 1), got {v!r}")
        if self.annotated_frames_per_utt < 0:
            raise SyntheticConfigError("annotated_frames_per_utt must be >= 0")
        lexicon = Lexicon()
        for slot, words in self.slots.items():
            for w in words:
                lexicon.lookup(w)  # raises naming an unknown word


def load_config(path: str | os.PathLike | None = None, **overrides) -> SyntheticConfig:
    """Read a YAML config (unknown keys are errors), apply overrides that are not None, validate."""

    config = load_dataclass(SyntheticConfig, path, SyntheticConfigError, **overrides)
    config.validate()
    return config


def plan_corpus(config: SyntheticConfig, corpus_dir: str | os.PathLike) -> list[Utterance]:
    """Write config.yaml, text, phones.ctm, words.ctm and the split lists."""
    out = Path(corpus_dir)
    out.mkdir(parents=True, exist_ok=True)
    lexicon = Lexicon()
    utts = make_sentences(
        config.num_utts,
        config.seed,
        lexicon,
        config.slots,
        config.templates,
        config.pause_probability,
        utt_prefix=f"{SPEAKER}-u",
    )
    rng = random.Random(config.seed + 1)
    for u in utts:
        assign_durations(u, rng, jitter=config.duration_jitter)
    ids = [u.utt for u in utts]
    order = ids[:]
    random.Random(config.seed + 2).shuffle(order)
    num_test = max(1, round(config.test_fraction * len(ids))) if len(ids) >= 3 else 0
    rest = order[num_test:]
    num_dev = max(1, round(config.dev_fraction * len(rest))) if len(rest) >= 2 else 0
    splits = {"test": sorted(order[:num_test]), "dev": sorted(rest[:num_dev]), "train": sorted(rest[num_dev:])}
    for name, members in splits.items():
        with atomic_write(out / f"{name}.list") as f:
            f.writelines(f"{u}\n" for u in members)
    write_table(out / "text", [(u.utt, u.text) for u in utts])
    write_ctm(out / "phones.ctm", {u.utt: u.phones for u in utts})
    write_ctm(out / "words.ctm", {u.utt: u.word_segments for u in utts})
    with atomic_write(out / "config.yaml") as f:
        yaml.safe_dump(asdict(config), f, sort_keys=True)
    return utts


def _smooth_random(
    rng: np.random.Generator, times: np.ndarray, amplitude: float, num_components: int = 3
) -> np.ndarray:
    """A slow random signal: a sum of sinusoids of random frequency (0.1-0.8 Hz) and phase."""
    freqs = rng.uniform(0.1, 0.8, num_components)
    phases = rng.uniform(0, 2 * np.pi, num_components)
    weights = rng.uniform(0.5, 1.0, num_components)
    signal = (weights[:, None] * np.sin(2 * np.pi * freqs[:, None] * times[None] + phases[:, None])).sum(0)
    return amplitude * signal / weights.sum()


@dataclass
class RenderedUtterance:
    frames: np.ndarray  # (T, H, W, 3) uint8 BGR
    landmarks: np.ndarray  # (T, 34, 2) image coordinates
    articulation: np.ndarray  # (T, 5)


def render_frames(
    phones: list[Segment],
    config: SyntheticConfig,
    index: int,
    clean: bool = False,
    renderer: FaceRenderer | None = None,
) -> RenderedUtterance:
    """Render one utterance. ``clean`` turns off head motion, lighting drift and noise (for tests)."""
    import cv2

    renderer = renderer or FaceRenderer()
    geom = renderer.geom
    rng = np.random.default_rng([config.seed, index])
    duration = phones[-1].end
    num_frames = max(1, int(math.floor(duration * config.frame_rate + 1e-6)))
    times = np.arange(num_frames) / config.frame_rate
    params = articulate(phones, times)
    motion = 0.0 if clean else 1.0
    dx = _smooth_random(rng, times, config.head_translation_px * motion)
    dy = _smooth_random(rng, times, config.head_translation_px * motion)
    angle = _smooth_random(rng, times, config.head_rotation_deg * motion)
    scale = 1.0 + _smooth_random(rng, times, config.head_scale * motion)
    gain = 1.0 + _smooth_random(rng, times, config.lighting_drift * motion)
    frames = np.empty((num_frames, geom.height, geom.width, 3), np.uint8)
    landmarks = np.empty((num_frames, 34, 2), np.float32)
    centre = geom.face_centre
    noise = np.empty((geom.height, geom.width, 3), np.float32)
    # OpenCV's generator is several times faster than numpy's for per-pixel noise; it is seeded
    # per utterance from the utterance's own generator, so the result does not depend on the job.
    cv2.setRNGSeed(int(rng.integers(2**31 - 1)))
    sigma = (float(config.sensor_noise),) * 3
    for k in range(num_frames):
        canonical_points = landmarks_from_parameters(params[k], geom)
        img = renderer.render(params[k], canonical_points)
        m = similarity_matrix(dx[k], dy[k], angle[k], scale[k], centre)
        img = cv2.warpAffine(img, m, (geom.width, geom.height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        img *= np.float32(gain[k])
        if not clean and config.sensor_noise > 0:
            img += cv2.randn(noise, 0.0, sigma)
        np.clip(img, 0.0, 254.5, out=img)
        img += 0.5
        frames[k] = img  # truncation after +0.5: rounding
        landmarks[k] = apply_similarity(m, canonical_points)
    return RenderedUtterance(frames, landmarks, params.astype(np.float32))


def encode_video(path: str | os.PathLike, frames: np.ndarray, frame_rate: float, crf: int = 18) -> None:
    """H.264 mp4 through PyAV, single-threaded and bit-exact so the same frames give the same bytes.

    x264's macroblock-tree rate control gives different bytes from run to run on these builds (seen
    with PyAV 18), so it is turned off; quality is kept by the constant rate factor.
    """
    import av

    with atomic_path(path) as tmp:
        with av.open(str(tmp), "w", format="mp4", container_options={"fflags": "+bitexact"}) as container:
            stream = container.add_stream("libx264", rate=Fraction(frame_rate).limit_denominator(1001))
            stream.width, stream.height = frames.shape[2], frames.shape[1]
            stream.pix_fmt = "yuv420p"
            stream.codec_context.thread_count = 1
            stream.options = {"crf": str(crf), "preset": "veryfast", "threads": "1", "x264-params": "mbtree=0"}
            for k, frame in enumerate(frames):
                video_frame = av.VideoFrame.from_ndarray(frame, format="bgr24")
                video_frame.pts = k
                for packet in stream.encode(video_frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)


def annotated_frames(num_frames: int, count: int) -> list[int]:
    """Frames of an utterance that get .pts annotations: evenly spread, away from the ends."""
    if count <= 0:
        return []
    return sorted({int(round((i + 1) * (num_frames - 1) / (count + 1))) for i in range(count)})


def render_corpus(corpus_dir: str | os.PathLike, utt_ids: list[str] | None = None, progress: bool = True) -> int:
    """Render the listed utterances (default: all) of a planned corpus; finished ones are skipped."""
    from tqdm import tqdm

    out = Path(corpus_dir)
    config = load_config(out / "config.yaml")
    ctm = read_ctm(out / "phones.ctm")
    order = list(read_dict(out / "text"))
    index = {u: i for i, u in enumerate(order)}
    utt_ids = order if utt_ids is None else utt_ids
    renderer = FaceRenderer()
    done = 0
    for utt in tqdm(utt_ids, desc="synthetic corpus render", disable=not progress, mininterval=5):
        if utt not in ctm:
            raise KeyError(f"{out}/phones.ctm: no timings for utterance {utt}")
        video = out / "video" / f"{utt}.mp4"
        if video.is_file():  # written last, atomically: its presence means the utterance is complete
            continue
        r = render_frames(ctm[utt], config, index[utt], renderer=renderer)
        for k in annotated_frames(len(r.frames), config.annotated_frames_per_utt):
            write_pts(out / "pts" / f"{utt}_{k:04d}.pts", r.landmarks[k])
        for sub, array in (("landmarks", r.landmarks), ("articulation", r.articulation)):
            (out / sub).mkdir(exist_ok=True)
            with atomic_path(out / sub / f"{utt}.npy") as tmp:
                np.save(tmp, array)
        encode_video(video, r.frames, config.frame_rate, config.crf)
        done += 1
    return done


def write_preview(corpus_dir: str | os.PathLike, png: str | os.PathLike, num_utts: int = 4, per_utt: int = 4) -> None:
    """A PNG grid of sample frames: each row one utterance, frames without and with landmarks."""
    import av
    import cv2

    out = Path(corpus_dir)
    utts = list(read_dict(out / "text"))[:num_utts]
    rows = []
    for utt in utts:
        with av.open(str(out / "video" / f"{utt}.mp4")) as c:
            frames = [f.to_ndarray(format="bgr24") for f in c.decode(video=0)]
        lms = np.load(out / "landmarks" / f"{utt}.npy")
        picks = np.linspace(0, len(frames) - 1, per_utt + 2).round().astype(int)[1:-1]
        tiles = []
        for k in picks:
            plain = frames[k].copy()
            drawn = frames[k].copy()
            for j, (x, y) in enumerate(lms[k]):
                colour = (0, 255, 0) if j < 20 else (255, 200, 0) if j < 29 else (0, 200, 255)
                cv2.circle(drawn, (int(round(x * 4)), int(round(y * 4))), 8, colour, -1, cv2.LINE_AA, 2)
            for img in (plain, drawn):
                cv2.putText(
                    img, f"{utt} #{k}", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
                )
            tiles.append(np.vstack([plain, drawn]))
        rows.append(np.hstack(tiles))
    sheet = np.vstack(rows)
    with atomic_path(png) as tmp:
        if not cv2.imwrite(str(tmp) + ".png", sheet):
            raise OSError(f"could not write {png}")
        os.replace(str(tmp) + ".png", tmp)


def write_data_dirs(corpus_dir: str | os.PathLike, data_dir: str | os.PathLike) -> dict[str, int]:
    """Write ``<data>/{train,dev,test}`` (video.scp, text, utt2spk, spk2utt, phones.ctm, words.ctm)."""

    from vsynth.data.datadir import subset_data_dir, utt2spk_to_spk2utt

    corpus = Path(corpus_dir).resolve()
    text = read_dict(corpus / "text")
    missing = [u for u in text if not (corpus / "video" / f"{u}.mp4").is_file()]
    if missing:
        raise FileNotFoundError(
            f"{corpus}: {len(missing)} video(s) missing, e.g. {corpus}/video/{missing[0]}.mp4; rerun the rendering"
        )
    staging = Path(data_dir) / "local" / "synthetic" / "all"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    write_table(staging / "video.scp", [(u, str(corpus / "video" / f"{u}.mp4")) for u in text])
    write_table(staging / "text", text.items())
    utt2spk = {u: SPEAKER for u in text}
    write_table(staging / "utt2spk", utt2spk.items())
    write_table(staging / "spk2utt", utt2spk_to_spk2utt(utt2spk))
    shutil.copyfile(corpus / "phones.ctm", staging / "phones.ctm")
    shutil.copyfile(corpus / "words.ctm", staging / "words.ctm")
    counts = {}
    for name in ("train", "dev", "test"):
        with open(corpus / f"{name}.list", encoding="utf-8") as f:
            keep = {line.strip() for line in f if line.strip()}
        dst = Path(data_dir) / name
        tmp = Path(data_dir) / f"{name}.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        counts[name] = subset_data_dir(staging, tmp, keep)
        if dst.exists():
            shutil.rmtree(dst)
        os.replace(tmp, dst)
    return counts

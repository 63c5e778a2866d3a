"""Animation-curve export (src/vsynth/animation.py): resampling, mouth curves, the viseme track, files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from vsynth.animation import (
    CURVES,
    SHAPES,
    AnimationError,
    build_prototypes,
    cues,
    export_utterance,
    mouth_curves,
    resample,
    viseme_weights,
    write_exports,
)
from vsynth.landmarks import NUM_POINTS


def _face(opening: float = 0.0, width: float = 40.0, jaw: float = 0.0) -> np.ndarray:
    """34 points: a mouth of the given width and inner opening, chin ``jaw`` px lower than at rest."""
    p = np.zeros((NUM_POINTS, 2))
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    p[:12] = np.c_[-0.5 * width * np.cos(a), 8 * np.sin(a)]  # outer lip, point 0 the left corner
    b = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    p[12:20] = np.c_[-0.35 * width * np.cos(b), -0.5 * opening * np.sin(b)]
    p[14], p[18] = [0, -0.5 * opening], [0, 0.5 * opening]  # inner-lip middles (dlib 62, 66)
    p[20:29] = np.c_[np.linspace(-60, 60, 9), 40 + jaw - np.abs(np.linspace(-4, 4, 9))]
    p[29:34] = np.c_[np.linspace(-10, 10, 5), np.full(5, -30.0)]
    return p


def test_exported_curves_resample_the_100_fps_stream_at_the_frame_centres():
    t = (np.arange(300) + 0.5) / 100  # 3 s at 100 fps
    stream = np.c_[np.sin(2 * np.pi * 1.5 * t), np.cos(2 * np.pi * 0.7 * t)]
    for fps in (24, 25, 30, 60):
        out = resample(stream, 100, fps)
        assert len(out) == round(300 * fps / 100)
        m = (np.arange(len(out)) + 0.5) / fps
        inside = (m > t[0]) & (m < t[-1])
        want = np.c_[np.sin(2 * np.pi * 1.5 * m), np.cos(2 * np.pi * 0.7 * m)]
        assert np.abs(out[inside] - want[inside]).max() < 1e-4, fps


def test_the_mouth_curves_measure_opening_width_rounding_and_jaw():
    neutral = _face()
    frames = np.stack([_face(10, 40, 0), _face(0, 30, 0), _face(0, 44, 6)])
    c = mouth_curves(frames, neutral, iod=50.0)
    assert np.allclose(c["lip_opening"], [10 / 50, 0, 0])
    assert np.allclose(c["mouth_width"], [40 / 50, 30 / 50, 44 / 50])
    assert np.allclose(c["protrusion"], [0, 0.25, -0.1])  # narrower than at rest: rounded
    assert c["jaw_opening"][2] > 0 and np.allclose(c["jaw_opening"][:2], 0)


def _prototypes():
    rng = np.random.default_rng(0)
    looks = {"A": _face(0, 40), "B": _face(2, 42), "C": _face(8, 44), "D": _face(14, 44, 6),
             "E": _face(5, 34), "F": _face(3, 28), "G": _face(1, 41), "H": _face(6, 42), "X": _face(0, 40, -1)}
    noisy = {s: [looks[s] + rng.normal(0, 0.3, looks[s].shape) for _ in range(5)] for s in SHAPES}
    return build_prototypes(noisy), looks


def test_the_viseme_track_covers_every_frame():
    protos, looks = _prototypes()
    frames = np.stack([looks["D"]] * 7 + [looks["F"]] * 1 + [looks["A"]] * 6)
    w = viseme_weights(frames, protos)
    assert w.shape == (14, len(SHAPES)) and np.allclose(w.sum(1), 1) and (w >= 0).all()
    shapes = [SHAPES[i] for i in w.argmax(1)]
    assert shapes[:7] == ["D"] * 7 and shapes[8:] == ["A"] * 6
    track = cues(shapes, 25.0, 0.06)  # the one-frame F (0.04 s) joins the longer neighbour
    assert [c["shape"] for c in track] == ["D", "A"]
    assert track[0]["start"] == 0 and track[-1]["end"] == pytest.approx(14 / 25)
    assert all(a["end"] == b["start"] for a, b in zip(track, track[1:]))
    assert [c["shape"] for c in cues(shapes, 25.0, 0.0)] == ["D", "F", "A"]
    no_h = build_prototypes({s: [looks[s]] for s in SHAPES if s != "H"})  # no /l/ in training
    assert no_h["missing"] == ["H"]
    w = viseme_weights(frames, no_h)
    assert np.allclose(w.sum(1), 1) and (w[:, SHAPES.index("H")] == 0).all()
    with pytest.raises(AnimationError, match="no mouth shape can be learnt"):
        build_prototypes({})


def test_an_export_writes_csv_json_and_rhubarb_tsv(tmp_path):
    protos, looks = _prototypes()
    stream = np.linspace(0, 1, 100)[:, None]  # 1 s at 100 fps: one "coefficient" that opens the mouth

    def to_points(c):
        return np.stack([_face(14 * v, 44, 6 * v) for v in c[:, 0]])

    doc = export_utterance("u1", stream, 100, 30, to_points, looks["X"], 50.0, protos, 0.06)
    write_exports(doc, tmp_path)
    rows = list(csv.DictReader((tmp_path / "u1.csv").open()))
    assert len(rows) == doc["num_frames"] == 30
    assert set(CURVES) <= set(rows[0]) and "x33" in rows[0] and "viseme_X" in rows[0]
    opening = np.array([float(r["lip_opening"]) for r in rows])
    assert opening[0] < 0.02 and opening[-1] > 0.25 and (np.diff(opening) >= -1e-9).all()
    back = json.loads((tmp_path / "u1.json").read_text())
    assert back["fps"] == 30 and len(back["landmarks"]) == 30 and len(back["landmarks"][0]) == NUM_POINTS
    assert back["visemes"]["shape"][-1] == "D"
    tsv = (tmp_path / "u1.rhubarb.tsv").read_text().splitlines()
    assert tsv[0].startswith("0.00\t") and tsv[-1] == "1.00\tX"
    with pytest.raises(AnimationError, match="utterance u2: empty"):
        export_utterance("u2", np.zeros((0, 1)), 100, 30, to_points, looks["X"], 50.0, protos, 0.06)

"""The rest of the face (issue 41): the head-motion AR model, the blinks' process and profile, laying
them over frames, and the stage-2 tool on the project's synthetic videos."""

import json

import numpy as np
import pytest
from conftest import ROOT, run, synthetic_renders

from vsynth.aam.face_motion import (
    FaceMotion,
    FaceMotionError,
    apply,
    blink_profile,
    blink_track,
    close_eyes,
    eye_boxes,
    fit_ar,
    head_matrix,
    head_track,
    load_model,
    simulate_ar,
    warp_frame,
)


def _model(**changes) -> FaceMotion:
    eyes = [[120, 100], [124, 97], [130, 97], [134, 100], [130, 103], [124, 103],
            [166, 100], [170, 97], [176, 97], [180, 100], [176, 103], [170, 103]]
    d = dict(fps=25.0, ar=[[1.2, -0.3]] * 4, noise=[0.001, 0.001, 0.3, 0.3], within_std=[0.01, 0.01, 0.8, 0.8],
             blink_rate=0.5, blink_frames=[4, 6, 8], blink_gap=0.4, eyes=eyes, origin=[150.0, 110.0], seed=3,
             videos=10, seconds=30.0, shut_eyes_cost=1.0)
    d.update(changes)
    return FaceMotion(**d)


def test_fit_ar_recovers_a_simulated_process():
    rng = np.random.default_rng(0)
    phi = np.array([1.3, -0.45])
    series = [simulate_ar(phi, 0.5, 400, rng) + 7.0 for _ in range(20)]  # offsets are removed per series
    got, sigma = fit_ar(series)
    assert got == pytest.approx(phi, abs=0.03) and sigma == pytest.approx(0.5, rel=0.05)
    with pytest.raises(FaceMotionError, match="too few frames"):
        fit_ar([np.zeros(3)])


def test_blinks_profile_rate_and_determinism():
    assert [round(blink_profile(k, 8), 2) for k in range(8)] == [0.33, 0.67, 1.0, 1.0, 0.8, 0.6, 0.4, 0.2]
    assert max(blink_profile(k, 3) for k in range(3)) == 1.0  # even a short blink shuts the eyes
    model = _model()
    rng = np.random.default_rng(0)
    closure = blink_track(model, 25 * 2400, rng)  # forty minutes: the rate's noise is 2%
    starts = np.count_nonzero((closure[1:] > 0) & (closure[:-1] == 0))
    assert starts / 2400 == pytest.approx(model.blink_rate, rel=0.08)
    assert blink_track(_model(blink_rate=0.0), 100, rng).max() == 0.0
    a, b = (blink_track(model, 300, np.random.default_rng(5)) for _ in range(2))
    assert np.array_equal(a, b)


def test_head_track_moves_as_modelled():
    model = _model()
    head = head_track(model, 2000, np.random.default_rng(1))
    assert head.shape == (2000, 4)
    phi1, phi2 = 1.2, -0.3  # an AR(2)'s variance: s^2 (1 - phi2) / ((1 + phi2) ((1 - phi2)^2 - phi1^2))
    stationary = 0.3 * np.sqrt((1 - phi2) / ((1 + phi2) * ((1 - phi2) ** 2 - phi1**2)))
    assert head[:, 2].std() == pytest.approx(stationary, rel=0.15)


def test_laying_motion_over_frames():
    rng = np.random.default_rng(2)
    frame = rng.integers(0, 255, (220, 300, 3), dtype=np.uint8)
    shut = np.full_like(frame, 200)
    eyes = np.asarray(_model().eyes, float)
    weight = eye_boxes(eyes, frame.shape[:2])
    assert weight.max() == pytest.approx(1.0, abs=0.05) and weight[5, 5] == 0.0
    assert close_eyes(frame, shut, weight, 0.0) is frame
    closed = close_eyes(frame, shut, weight, 1.0)
    assert abs(int(closed[100, 127, 0]) - 200) <= 3 and np.array_equal(closed[10:30, 10:30], frame[10:30, 10:30])
    assert np.array_equal(warp_frame(frame, head_matrix(np.zeros(4), [150, 110])), frame)  # no motion: the frame
    moved = warp_frame(frame, head_matrix(np.array([0.0, 0.0, 3.0, 0.0]), [150, 110]))
    assert np.array_equal(moved[:, 10:290], frame[:, 7:287])  # a 3 px shift right
    frames = [frame] * 30
    once, again = apply(_model(), frames, "u1", shut), apply(_model(), frames, "u1", shut)
    assert all(np.array_equal(x, y) for x, y in zip(once, again))  # a video's motion is seeded by its id
    other = apply(_model(), frames, "u2", shut)
    assert not all(np.array_equal(x, y) for x, y in zip(once, other))
    still = apply(_model(noise=[0.0] * 4, blink_rate=0.0), frames, "u1", None)
    assert all(np.array_equal(x, frame) for x in still)


def _portrait():
    """A speaker on a plain backdrop: a face (an ellipse of skin under a cap of hair) on a neck and
    shoulders reaching the frame's bottom, with 68 points laid on the face as dlib's lie."""
    import cv2

    rng = np.random.default_rng(4)
    img = np.empty((220, 300, 3), np.uint8)
    img[:] = (200, 160, 40)  # BGR: a blue backdrop
    cv2.rectangle(img, (128, 130), (172, 220), (100, 130, 190), -1)  # the neck
    cv2.fillConvexPoly(img, np.array([[40, 220], [110, 175], [190, 175], [260, 220]], np.int32), (60, 70, 110))
    cv2.ellipse(img, (150, 78), (46, 44), 0, 180, 360, (30, 40, 60), -1)  # hair
    cv2.ellipse(img, (150, 100), (40, 52), 0, 0, 360, (140, 170, 220), -1)  # skin
    img = np.clip(img.astype(int) + rng.integers(-6, 7, img.shape), 0, 255).astype(np.uint8)
    t = np.linspace(np.pi, 0, 17)
    pts = np.zeros((68, 2))
    pts[:17] = np.c_[150 - 38 * np.cos(t), 100 + 50 * np.sin(t)]  # the jaw, chin at 8
    pts[17:27] = np.c_[np.linspace(118, 182, 10), np.full(10, 72.0)]  # brows
    pts[27:36] = np.c_[np.full(9, 150.0), np.linspace(82, 112, 9)]
    pts[36:48] = np.c_[np.r_[np.linspace(122, 138, 6), np.linspace(162, 178, 6)], np.full(12, 88.0)]
    pts[48:68] = np.c_[np.linspace(132, 168, 20), 128 + 4 * np.sin(np.linspace(0, 2 * np.pi, 20))]
    return img, pts


def test_the_speakers_outline_moves_and_the_backdrop_stays(tmp_path):
    """Stage 2 outlines the speaker on the background (GrabCut from the face's points): the face, hair
    and shoulders inside, the backdrop's corners outside, [] for a frame with no backdrop. The head's
    motion then moves what the mask covers and leaves the backdrop as it is, on BGR frames and on the
    encoder's planes alike; a model saved before outlines existed moves the whole frame."""
    import cv2

    from vsynth.aam.face_motion import person_mask, person_polygon, warp_frame
    from vsynth.aam.render import write_video
    from vsynth.media import read_video

    img, pts = _portrait()
    outline = person_polygon(img, pts)
    region = np.zeros(img.shape[:2], np.uint8)
    cv2.fillPoly(region, [np.array(outline, np.int32)], 1)
    face = np.zeros_like(region)
    cv2.ellipse(face, (150, 100), (36, 48), 0, 0, 360, 1, -1)
    assert region[face > 0].mean() > 0.97 and region[60:75, 120:180].mean() > 0.9  # face and hair
    assert region[205:215, 80:220].mean() > 0.9 and region[:40, :60].max() == 0 and region[:40, -60:].max() == 0
    assert person_polygon(np.full_like(img, 128), pts) == []
    model = _model(person=outline)
    mask = person_mask(model, img.shape[:2])
    assert mask.max() == 1.0 and mask[0, 0] == 0.0 and person_mask(_model(), img.shape[:2]) is None
    m = np.array([[1.0, 0.01, 1.5], [-0.01, 1.0, -1.0]])
    moved = warp_frame(img, m, mask)
    whole = warp_frame(img, m)
    still = mask == 0
    assert np.array_equal(moved[still], img[still]) and np.array_equal(moved[mask == 1], whole[mask == 1])
    frames = [img] * 6
    write_video(tmp_path / "planes.mp4", frames, 25.0, warps=np.stack([m] * 6), warp_mask=mask)
    write_video(tmp_path / "bgr.mp4", [moved] * 6, 25.0)
    a, b = (np.stack(read_video(tmp_path / f)).astype(float) for f in ("planes.mp4", "bgr.mp4"))

    def psnr(x, y):
        return 10 * np.log10(255**2 / ((x - y) ** 2).mean())

    assert psnr(a[:, still], b[:, still]) > 45  # the backdrop: the same in both
    truth = np.stack([moved] * 6).astype(float)  # as close to the moved frames as the BGR path (noisy chroma)
    assert psnr(a, truth) > psnr(b, truth) - 1.0
    with pytest.raises(ValueError, match="a motion mask of"):
        write_video(tmp_path / "x.mp4", frames, 25.0, warps=np.stack([m] * 6), warp_mask=mask[:-1])
    saved = tmp_path / "old.json"
    old = {k: v for k, v in _model().__dict__.items() if k != "person"}
    saved.write_text(json.dumps(old))
    assert FaceMotion.load(saved).person == []


def test_face_motion_tool_on_synthetic_videos(tmp_path):
    """Stage 2's tool learns from videos and the renderer lays the motion over its frames; a model file
    that is not one is refused, naming it."""
    from vsynth.media import write_png
    from vsynth.synthetic.corpus import encode_video

    lines = []
    for i, (u, r) in enumerate(synthetic_renders(3)):
        encode_video(tmp_path / f"{u.utt}.mp4", np.stack(r.frames), 25.0)
        lines.append(f"{u.utt} {tmp_path / f'{u.utt}.mp4'}")
        if i == 0:
            background = r.frames[0]
    (tmp_path / "video.scp").write_text("\n".join(lines) + "\n")
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    write_png(model_dir / "background.png", background)
    h, w = background.shape[:2]
    (model_dir / "background.json").write_text(json.dumps({"frame_rate": 25.0, "pose": [0, 0, 0, 0], "height": h,
                                                           "width": w}))
    out = tmp_path / "fm" / "face_motion.json"
    out.parent.mkdir()
    py = str(ROOT / ".venv/bin/python")
    run([py, "-m", "vsynth.bin.face_motion", "--max-videos", "3", str(tmp_path / "video.scp"), str(model_dir),
         str(out)], tmp_path)
    model, shut = load_model(out)
    assert model.videos == 3 and model.fps == 25.0 and len(model.eyes) == 12
    assert (shut is None) == (model.blink_rate == 0)
    frames = [background] * 20
    assert len(apply(model, frames, "x", shut)) == 20
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(FaceMotionError, match="bad.json: not a face-motion model"):
        load_model(bad)

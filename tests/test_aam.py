"""The AAM: shape/appearance models, warping, fitting, tracking, resuming and rendering, on the
project's own synthetic faces (exact landmarks)."""

import io
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, make_video, run, synthetic_renders

from vsynth.aam.config import load_aam_config
from vsynth.aam.detect import NoFaceError
from vsynth.aam.fit import Fitter
from vsynth.aam.model import build_aam
from vsynth.aam.render import Renderer
from vsynth.aam.track import downsample, track_frames, upsample
from vsynth.synthetic.corpus import encode_video


def _settings(**changes) -> dict:
    """build_aam's settings: the shipped conf/aam.yaml's, with changes."""
    c = load_aam_config(ROOT / "conf/aam.yaml")
    keys = ("colour", "photometric", "shape_variance", "texture_variance", "dim", "margin")
    return {**{k: getattr(c, k) for k in keys}, **changes}


@pytest.fixture(scope="module")
def synthetic_clips():
    """Four rendered synthetic utterances: (frames, true landmarks) each."""
    return [(list(r.frames), r.landmarks.astype(float)) for _, r in synthetic_renders(4)]


@pytest.fixture(scope="module")
def model(synthetic_clips):
    images, shapes = [], []
    for frames, lms in synthetic_clips[:3]:
        for k in range(0, len(frames), 4):
            images.append(frames[k])
            shapes.append(lms[k])
    return build_aam(images, shapes, **_settings(dim=20))


def test_shape_model_keeps_the_variance_asked_for(synthetic_clips):
    images = [f for frames, _ in synthetic_clips[:2] for f in frames[::3]]
    shapes = [s for _, lms in synthetic_clips[:2] for s in lms[::3]]
    loose = build_aam(images, shapes, **_settings(shape_variance=0.90, dim=5))
    tight = build_aam(images, shapes, **_settings(shape_variance=0.99, dim=5))
    assert loose.variance_kept["shape"] >= 0.90 and tight.variance_kept["shape"] >= 0.99
    assert loose.num_shape < tight.num_shape
    modes = tight.shape_modes
    assert np.allclose(modes @ modes.T, np.eye(len(modes)), atol=1e-8)
    # Shape modes carry no similarity motion (that is the pose's job).
    c = (tight.mean_shape - tight.mean_shape.mean(0)).ravel()
    assert np.abs(modes @ c).max() < 1e-6 and np.abs(modes @ np.tile([1.0, 0.0], 34)).max() < 1e-6


def test_photometric_normalisation_removes_a_planted_gain_and_bias(model, synthetic_clips):
    """A global per-channel gain and bias (a lighting and white-balance change) leaves the AAM vector
    of a frame as it was under photometric normalisation; without it the vector moves by standard
    deviations. Under the frame's tracked gain and bias the texture comes back lit as it was."""
    assert model.photometric == "gain_bias"  # the shipped conf/aam.yaml's
    images = [f for frames, _ in synthetic_clips[:3] for f in frames[::4]]
    shapes = [s for _, lms in synthetic_clips[:3] for s in lms[::4]]
    raw = build_aam(images, shapes, **_settings(dim=20, photometric="none"))
    gain, bias = np.array([0.8, 0.9, 0.95]), np.array([15.0, 10.0, 5.0])  # BGR; no clipping at 0 or 255
    frames, lms = synthetic_clips[3]  # not used to build the models
    for k in (10, len(frames) // 2):
        image, shape = frames[k], lms[k]
        lit = np.clip(np.round(image * gain + bias), 0, 255).astype(np.uint8)
        moved = {}
        for name, m in (("gain_bias", model), ("none", raw)):
            p = m.params_from_shape(shape)[0]
            c0 = m.encode(p, m.texture_params(m.texture(image, shape)))
            c1 = m.encode(p, m.texture_params(m.texture(lit, shape)))
            moved[name] = float(np.abs((c1 - c0) / np.sqrt(m.combined_eigenvalues)).max())
        assert moved["gain_bias"] < 0.05 and moved["none"] > 1.0, (k, moved)
        texture = model.texture(lit, shape)
        lighting = model.photometric_params(texture)
        unlit = model.photometric_params(model.texture(image, shape))
        assert np.allclose(lighting[:, 0] / unlit[:, 0], gain, atol=0.01)
        b_a = model.texture_params(texture)
        relit, in_model_frame = model.texture_from_params(b_a, lighting), model.texture_from_params(b_a)
        assert np.abs(relit - texture).mean() < np.abs(in_model_frame - texture).mean() / 3


def test_params_shape_round_trip(model, synthetic_clips):
    shape = synthetic_clips[3][1][10]
    p, q = model.params_from_shape(shape)
    again = model.params_from_shape(model.shape_from_params(p, q))
    assert np.allclose(again[0], p, atol=1e-6) and np.allclose(again[1], q, atol=1e-9)
    c = np.random.default_rng(0).normal(size=model.dim) * np.sqrt(model.combined_eigenvalues)
    p2, b2 = model.decode(c)
    assert np.allclose(model.encode(p2, b2), c, atol=1e-6)


def test_the_fitters_projection_is_the_models_round_trip(model, synthetic_clips):
    """Fitter.project (complex arithmetic, constants precomputed) gives params_from_shape and then
    shape_from_params, for shapes off the model, at other scales and rotations; and the fitter's
    precomputed composition gives the warp's per-point affines."""
    fitter = Fitter(model)
    rng = np.random.default_rng(8)
    for k in (0, 17, 40):
        shape = synthetic_clips[3][1][k]
        angle, scale = rng.uniform(-0.3, 0.3), rng.uniform(0.7, 1.4)
        rot = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        shape = (shape - shape.mean(0)) @ rot.T + shape.mean(0) + rng.normal(0, 2.0, size=shape.shape)
        p, q = model.params_from_shape(shape)
        fp, fq, fshape = fitter.project(shape)
        assert np.allclose(fp, p, atol=1e-9) and np.allclose(fq, q, atol=1e-12)
        assert np.allclose(fshape, model.shape_from_params(p, q), atol=1e-9)
        # The warp's per-point linear parts, as one product with the shape, against their definition
        # (each triangle's affine from the reference mesh, averaged over a point's triangles).
        lin = (fitter.composer @ shape).reshape(-1, 2, 2).transpose(0, 2, 1)
        assert np.allclose(lin, fitter._vertex_affines(model.vertices(shape)), atol=1e-9)


def test_rendering_paints_the_meshs_region_only_and_as_on_a_larger_canvas(model, synthetic_clips):
    """The renderer works on the mesh's bounding box (widened by the mask's reach): the same frame
    inside a larger canvas gets the same pixels, and outside the region the frame is untouched,
    also where the mesh runs off the frame."""
    import cv2

    frames, lms = synthetic_clips[3]
    background = frames[0]
    renderer = Renderer(model)
    c = np.random.default_rng(1).normal(size=model.dim) * np.sqrt(model.combined_eigenvalues) * 0.5
    pose = np.array(model.params_from_shape(lms[10])[1])
    painted = renderer.paint(c, pose, background)
    pad = 60
    big = cv2.copyMakeBorder(background, pad, pad, pad, pad, cv2.BORDER_REFLECT)
    shifted = pose + np.array([0.0, 0.0, pad, pad])
    on_big = renderer.paint(c, shifted, big)
    assert np.array_equal(on_big[pad:-pad, pad:-pad], painted)
    assert np.array_equal(on_big[:pad], big[:pad])  # nothing painted far from the mesh
    changed = np.nonzero(np.any(painted != background, axis=2))
    verts = model.vertices(model.shape_from_params(model.decode(c)[0], pose))
    assert changed[0].min() >= verts[:, 1].min() - 20 and changed[1].max() <= verts[:, 0].max() + 20
    # The mesh half off the frame: no error, and the rest of the frame is the background's.
    off = pose + np.array([0.0, 0.0, -verts[:, 0].mean(), 0.0])
    edge = renderer.paint(c, off, background)
    assert edge.shape == background.shape and np.array_equal(edge[:, 200:], background[:, 200:])
    assert not np.array_equal(edge[:, :20], background[:, :20])
    gone = renderer.paint(c, pose + np.array([0.0, 0.0, 5000.0, 0.0]), background)
    assert np.array_equal(gone, background)


def _paint_in_steps(renderer, c, pose, background):
    """The renderer's definition in separate steps: each region pixel's reference coordinates from
    its triangle's affine map, cv2.remap's bilinear sampling of the texture, and a float32 blend
    with the feathered mask (what the one compiled pass must reproduce)."""
    import cv2

    model, w = renderer.model, renderer.model.warp
    p, b_a = model.decode(np.asarray(c, float))
    shape = model.shape_from_params(p, pose)
    tex = model.texture_from_params(b_a).reshape(w.num_pixels, model.channels) * renderer.gain + renderer.offset
    ref = renderer.base.copy()
    ref[w.pixel_rows, w.pixel_cols] = tex
    verts = model.vertices(shape)
    k = int(2 * round(renderer.feather) + 1)
    reach = k + int(np.ceil(4 * renderer.feather / 2)) + 2
    height, width = background.shape[:2]
    x0, y0 = np.clip(np.floor(verts.min(0)).astype(int) - reach, 0, [width, height])
    x1, y1 = np.clip(np.ceil(verts.max(0)).astype(int) + reach + 1, 0, [width, height])
    map_x, map_y, tri_map = w.reference_maps(verts - (x0, y0), (y1 - y0, x1 - x0))
    painted = cv2.remap(ref, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    mask = cv2.GaussianBlur(cv2.erode((tri_map >= 0).astype(np.float32), np.ones((k, k), np.uint8)), (0, 0), 2.0)
    m = mask[:, :, None]
    region = background[y0:y1, x0:x1].astype(np.float32)
    out = background.copy()
    out[y0:y1, x0:x1] = np.clip(region * (np.float32(1) - m) + painted * m + np.float32(0.5), 0, 255).astype(np.uint8)
    return out


def test_rendering_in_one_pass_is_remap_and_blend_and_batches_agree(model, synthetic_clips):
    """The compiled pass (affine map, sampling, blend per pixel) paints what the affine maps,
    cv2.remap and the blend give one after another, byte for byte, also with the mesh part off the
    frame (coordinates beyond the texture, the border replicated); painting many frames at once
    (the model's algebra batched, in blocks or not) gives the frames one at a time, within one grey
    level."""
    frames, lms = synthetic_clips[3]
    background = frames[0]
    renderer = Renderer(model, reference=(background, lms[0]))
    rng = np.random.default_rng(7)
    cs = rng.normal(size=(12, model.dim)) * np.sqrt(model.combined_eigenvalues) * 0.7
    pose = np.array(model.params_from_shape(lms[10])[1])
    verts = model.vertices(model.shape_from_params(model.decode(cs[0])[0], pose))
    for q in (pose, pose + np.array([0.05, 0.02, 0.0, 0.0]), pose + np.array([0.0, 0.0, -verts[:, 0].mean(), 0.0])):
        for c in cs[:4]:
            assert np.array_equal(renderer.paint(c, q, background), _paint_in_steps(renderer, c, q, background))
    one_by_one = np.stack([renderer.paint(c, pose, background) for c in cs])
    batched = np.stack(renderer.paint_frames(cs, pose, background))
    assert np.abs(batched.astype(int) - one_by_one).max() <= 1
    assert (batched != one_by_one).mean() < 1e-4
    assert len(renderer.paint_frames(cs[:3], np.tile(pose, (3, 1)), background)) == 3
    renderer.block = 5  # the algebra a block at a time: 5, 5 and 2 frames
    in_blocks = np.stack(renderer.paint_frames(cs, pose, background))
    assert len(in_blocks) == 12 and np.abs(in_blocks.astype(int) - one_by_one).max() <= 1


def test_the_triangle_map_gives_each_pixel_centre_the_triangle_that_holds_it(model):
    """The mesh's raster: a pixel is marked with a triangle whose closed interior holds its centre
    (the vertices at 1/16 pixel), the last such triangle where several share it, and -1 exactly
    where no triangle holds it; a mesh off the image's edge is cut at it."""
    w = model.warp
    rng = np.random.default_rng(3)
    for k in range(3):
        c = rng.normal(size=model.dim) * np.sqrt(model.combined_eigenvalues) * 0.7
        verts = model.vertices(model.shape_from_params(model.decode(c)[0], np.zeros(4)))
        local = verts - verts.min(0) + (4.3, -6.0 if k == 2 else 2.7)
        shape_hw = (int(np.ceil(local[:, 1].max())) + 3, int(np.ceil(local[:, 0].max())) + 3)
        tri_map = w.triangle_map(local, shape_hw)
        q = np.round(local * 16) / 16
        yy, xx = np.mgrid[0 : shape_hw[0], 0 : shape_hw[1]]
        inside = np.zeros((len(w.triangles),) + shape_hw, bool)
        for t, (a, b, d) in enumerate(w.triangles):
            e1, e2 = q[b] - q[a], q[d] - q[a]
            det = e1[0] * e2[1] - e1[1] * e2[0]
            if det == 0:
                continue
            px, py = xx - q[a, 0], yy - q[a, 1]
            u, v = (px * e2[1] - py * e2[0]) / det, (py * e1[0] - px * e1[1]) / det
            inside[t] = (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
        last = np.where(inside.any(0), len(w.triangles) - 1 - np.argmax(inside[::-1], 0), -1)
        assert np.array_equal(tri_map, last)
        assert (tri_map >= 0).sum() > 1000


def test_head_motion_on_the_encoder_planes_is_the_frame_moved(synthetic_clips, tmp_path):
    """write_video's ``warps`` move the I420 planes as cv2.warpAffine moves the BGR frame: no motion
    changes nothing, a shift by 2 px is the planes shifted by 2 and 1 samples, and a small turn and
    shift decode to what the moved BGR frames decode to (within the chroma's rounding); a warp per
    frame or the file is refused."""
    import cv2

    from vsynth.aam.face_motion import head_matrix, warp_frame
    from vsynth.aam.render import i420_planes, warp_i420, write_video
    from vsynth.media import read_video

    frames = [f[:-2] for f in synthetic_clips[2][0][:12]]
    h, w = frames[0].shape[:2]
    yuv = cv2.cvtColor(frames[0], cv2.COLOR_BGR2YUV_I420)
    assert np.array_equal(warp_i420(yuv, head_matrix(np.zeros(4), (w / 2, h / 2)), h, w), yuv)
    moved = warp_i420(yuv, head_matrix(np.array([0.0, 0.0, 2.0, 0.0]), (w / 2, h / 2)), h, w)
    for a, b, s in zip(i420_planes(yuv, h, w), i420_planes(moved, h, w), (2, 1, 1)):
        assert np.array_equal(b[:, s:], a[:, :-s]) and np.array_equal(b[:, :s], np.repeat(a[:, :1], s, 1))
    rng = np.random.default_rng(5)
    moves = np.stack([head_matrix(np.array([0.01, 0.02, 1.5, -0.8]) * rng.uniform(0.5, 1.5), (w / 2, h / 2))
                      for _ in frames])
    write_video(tmp_path / "planes.mp4", frames, 25.0, warps=moves)
    write_video(tmp_path / "bgr.mp4", [warp_frame(f, m) for f, m in zip(frames, moves)], 25.0)
    a, b = (np.stack(read_video(tmp_path / f)).astype(float) for f in ("planes.mp4", "bgr.mp4"))
    truth = np.stack([warp_frame(f, m) for f, m in zip(frames, moves)]).astype(float)
    assert a.shape == truth.shape and 10 * np.log10(255**2 / ((a - b) ** 2).mean()) > 38
    assert 10 * np.log10(255**2 / ((a - truth) ** 2).mean()) > 35
    with pytest.raises(ValueError, match="few.mp4: 11 head motions for 12 frames"):
        write_video(tmp_path / "few.mp4", frames, 25.0, warps=moves[:11])
    assert not (tmp_path / "few.mp4").exists()


def test_written_video_decodes_to_its_frames(synthetic_clips, tmp_path):
    """write_video's H.264 (yuv420p converted by OpenCV, BT.601 studio range) decodes to the frames
    it was given: no channel shifted by 1.5 grey levels or more on average (the encoder's own
    conversion shifted blue and red by 2), 35 dB or better on these noisy frames; an odd frame size
    is padded to even, and the audio is muxed."""
    from vsynth.aam.render import write_video
    from vsynth.media import probe_video, read_video

    frames = [f[:-1, :-1] for f in synthetic_clips[3][0][:20]]  # odd height and width
    audio = (np.sin(np.arange(16000) / 8.0) * 3000).astype(np.int16)
    write_video(tmp_path / "v.mp4", frames, 25.0, audio, 16000)
    info = probe_video(tmp_path / "v.mp4")
    assert (info.num_frames, info.width % 2, info.height % 2, info.has_audio) == (20, 0, 0, True)
    back = np.stack(read_video(tmp_path / "v.mp4"))[:, : frames[0].shape[0], : frames[0].shape[1]].astype(float)
    src = np.stack(frames).astype(float)
    assert np.abs(back.mean((0, 1, 2)) - src.mean((0, 1, 2))).max() < 1.5
    assert 10 * np.log10(255**2 / ((back - src) ** 2).mean()) > 35


def test_a_recording_is_muxed_as_it_is_and_the_index_comes_first(synthetic_clips, tmp_path):
    """Lip sync keeps the recording's own audio: a 44.1 kHz stereo mp3 goes into the mp4 at 44.1 kHz
    in two channels, each channel its own (not the 16 kHz mono the recogniser reads); and every mp4
    is laid out for the web, its index (moov) before its data (mdat)."""
    import av

    from vsynth.aam.render import write_video
    from vsynth.media import read_audio_native

    t = np.arange(44100) / 44100
    stereo = np.stack([np.sin(2 * np.pi * 440 * t), np.sin(2 * np.pi * 660 * t)], 1) * 8000
    mp3 = tmp_path / "speech.mp3"
    with av.open(str(mp3), "w") as c:
        s = c.add_stream("mp3", rate=44100)
        s.layout = "stereo"
        frame = av.AudioFrame.from_ndarray(stereo.astype(np.int16).reshape(1, -1), format="s16", layout="stereo")
        frame.sample_rate = 44100
        for p in s.encode(frame):
            c.mux(p)
        for p in s.encode():
            c.mux(p)
    audio, rate = read_audio_native(mp3)
    assert rate == 44100 and audio.shape[1] == 2 and abs(len(audio) - 44100) < 3000
    frames = [f for f in synthetic_clips[3][0][:25]]
    write_video(tmp_path / "v.mp4", frames, 25.0, audio, rate)
    data = (tmp_path / "v.mp4").read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")
    with av.open(str(tmp_path / "v.mp4")) as c:
        stream = c.streams.audio[0]
        assert (stream.rate, stream.channels) == (44100, 2)
        decoded = np.concatenate([f.to_ndarray().reshape(2, -1) for f in c.decode(stream)], 1)  # AAC: planar
    spectra = np.abs(np.fft.rfft(decoded[:, 4096:4096 + 16384], axis=1))
    peaks = np.fft.rfftfreq(16384, 1 / 44100)[spectra.argmax(1)]
    assert abs(peaks[0] - 440) < 10 and abs(peaks[1] - 660) < 10  # left stays left, right right
    write_video(tmp_path / "m.mp4", frames, 25.0, audio[:, 0], rate)  # mono stays mono
    with av.open(str(tmp_path / "m.mp4")) as c:
        assert c.streams.audio[0].channels == 1


def test_warp_unwarp_round_trip(model, synthetic_clips):
    frames, lms = synthetic_clips[3]
    image, shape = frames[20], lms[20]
    texture = model.texture(image, shape).reshape(model.warp.num_pixels, 3)
    canvas, cover = model.warp.warp_to_image(texture, model.vertices(shape), image.shape[:2])
    import cv2

    inner = cv2.erode(cover, np.ones((5, 5), np.uint8)) > 0.5
    assert inner.sum() > 1500
    diff = np.abs(canvas[inner] - image[inner].astype(np.float32))
    assert diff.mean() < 3.0


def test_fit_converges_from_the_mean_shape_a_few_pixels_off_on_unseen_frames(model, synthetic_clips):
    import cv2

    frames, lms = synthetic_clips[3]  # not used to build the model
    rng = np.random.default_rng(5)
    fitter = Fitter(model)
    for k in range(5, len(frames), max(1, len(frames) // 5)):
        truth = lms[k]
        p, pose = model.params_from_shape(truth)
        angle = rng.uniform(0, 2 * np.pi)
        # The mean shape at the true pose, shifted by 4 pixels: shape and position must both be found.
        start = model.shape_from_params(np.zeros_like(p), pose) + 4.0 * np.array([np.cos(angle), np.sin(angle)])
        r = fitter.fit(cv2.cvtColor(frames[k], cv2.COLOR_BGR2GRAY), start)
        before = np.linalg.norm(start - truth, axis=1).mean()
        after = np.linalg.norm(r.shape - truth, axis=1).mean()
        assert before > 3.9 and after < 0.5, (k, before, after)


def test_fit_returns_its_best_iterate_never_worse_than_its_start(model, synthetic_clips):
    """Project-out inverse composition is not a descent method: the fit keeps the iterate of the lowest
    error, so its result is never worse than where it started, whatever the iteration budget."""
    import cv2

    frames, lms = synthetic_clips[3]
    rng = np.random.default_rng(11)
    for budget in (1, 3, 20):
        fitter = Fitter(model, max_iterations=budget, tolerance=0.0)
        for k in range(0, len(frames), max(1, len(frames) // 4)):
            grey = cv2.cvtColor(frames[k], cv2.COLOR_BGR2GRAY)
            start = lms[k] + rng.normal(0, 1.5, size=lms[k].shape)
            r = fitter.fit(grey, start)
            projected = model.shape_from_params(*model.params_from_shape(start))
            assert r.error <= fitter.error(grey, projected) + 1e-6
            assert r.error == pytest.approx(fitter.error(grey, r.shape), abs=1e-4)  # the error is the shape's


def test_fit_recovers_a_known_instance(model, synthetic_clips):
    rng = np.random.default_rng(3)
    background = synthetic_clips[3][0][0]
    renderer = Renderer(model, feather=0)
    fitter = Fitter(model)
    for trial in range(3):
        c = rng.normal(size=model.dim) * np.sqrt(model.combined_eigenvalues) * 0.7
        pose = np.array([0.02 * rng.normal(), 0.02 * rng.normal(), 3 * rng.normal(), 3 * rng.normal()])
        image = renderer.paint(c, pose, background)
        p_true, _ = model.decode(c)
        truth = model.shape_from_params(p_true, pose)
        import cv2

        start = truth + 3.0 * rng.normal(0, 1.0, size=2)  # the whole shape shifted by a few pixels
        r = fitter.fit(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), start)
        err = np.linalg.norm(r.shape - truth, axis=1).mean()
        assert err < 0.5, (trial, err)
        assert np.linalg.norm(start - truth, axis=1).mean() > 1.0  # the fit did move it


def test_tracking_follows_true_landmarks(model, synthetic_clips):
    frames, lms = synthetic_clips[3]  # not used to build the model
    track = track_frames(frames, model, Fitter(model), "synthetic clip")
    err = np.linalg.norm(track.landmarks - lms, axis=2).mean()
    assert err < 1.0
    assert track.features.shape == (len(frames), model.dim) and np.isfinite(track.features).all()


def test_video_without_a_face_fails_naming_it(model, tmp_path):
    from vsynth.media import read_video

    video = make_video(tmp_path / "noface.mp4", seconds=0.4)
    with pytest.raises(NoFaceError, match="utterance x \\(.*noface.mp4\\): no detectable face in any of its 10 frames"):
        track_frames(read_video(video), model, Fitter(model), f"utterance x ({video})")


def test_upsampling_to_100_fps():
    t = np.arange(75) / 25.0
    values = np.stack([np.sin(2 * np.pi * 1.3 * t), np.cos(2 * np.pi * 0.7 * t)], 1)
    up = upsample(values, 25.0, 100.0)
    assert up.shape == (300, 2)
    # Frame n at 100 fps stands for time (n + 0.5) / 100; video frame k for (k + 0.5) / 25.
    t_up = (np.arange(300) + 0.5) / 100 - 0.5 / 25
    truth = np.stack([np.sin(2 * np.pi * 1.3 * t_up), np.cos(2 * np.pi * 0.7 * t_up)], 1)
    inner = slice(4, 296)  # the first and last 20 ms hold the end values
    assert np.abs(up[inner] - truth[inner]).max() < 0.01
    assert np.allclose(up[0], values[0]) and np.allclose(up[-1], values[-1])
    back = downsample(up, 100.0, 25.0, 75)
    assert np.abs(back[1:-1] - values[1:-1]).max() < 1e-3
    assert np.abs(back - values).max() < 0.02  # the held end values bend the spline a little


def _write_synthetic_scp(tmp_path: Path, synthetic_clips, n: int) -> Path:
    lines = []
    for i, (frames, _) in enumerate(synthetic_clips[:n]):
        path = tmp_path / "videos" / f"synth-u{i:04d}.mp4"
        encode_video(path, np.stack(frames), 25.0)
        lines.append(f"synth-u{i:04d} {path}\n")
    scp = tmp_path / "video.scp"
    scp.write_text("".join(lines))
    return scp


def test_track_tool_resumes_to_identical_output(model, synthetic_clips, tmp_path):
    import kaldiio

    model_path = tmp_path / "aam.npz"
    model.save(model_path)
    scp = _write_synthetic_scp(tmp_path, synthetic_clips, 3)
    track = [str(ROOT / ".venv/bin/python"), "-m", "vsynth.bin.aam_track", "--config", str(ROOT / "conf/aam.yaml")]
    run([*track, str(model_path), str(scp), str(tmp_path / "whole")], tmp_path)
    # A "killed" run: only the first utterance was done, and a temporary file was left behind.
    partial = tmp_path / "partial.scp"
    partial.write_text(scp.read_text().splitlines(True)[0])
    run([*track, str(model_path), str(partial), str(tmp_path / "resumed")], tmp_path)
    (tmp_path / "resumed" / "utt" / ".synth-u0001.junk.tmp.npz").write_bytes(b"half written")
    run([*track, str(model_path), str(scp), str(tmp_path / "resumed")], tmp_path)
    for name in ("feats.ark", "landmarks.ark", "pose.ark", "utt2num_frames"):
        assert (tmp_path / "whole" / name).read_bytes() == (tmp_path / "resumed" / name).read_bytes(), name
    feats = dict(kaldiio.load_scp(str(tmp_path / "resumed" / "feats.scp")))
    assert sorted(feats) == ["synth-u0000", "synth-u0001", "synth-u0002"]
    frames = len(synthetic_clips[0][0])
    assert feats["synth-u0000"].shape == (frames * 4, model.dim)


def test_model_dimension_is_checked(synthetic_clips):
    images = [synthetic_clips[0][0][k] for k in range(0, 12, 3)]
    shapes = [synthetic_clips[0][1][k] for k in range(0, 12, 3)]
    with pytest.raises(ValueError, match="AAM vector of 30 dimensions needs more annotated frames"):
        build_aam(images, shapes, **_settings(dim=30))


def test_articulation_measures_aperture_over_width_at_phone_centres():
    from vsynth.aam.articulation import CLOSURE_RATIO, aperture_width, articulation, phone_centres, table_lines
    from vsynth.data.ctm import Segment

    def mouth(aperture, width=40.0):
        p = np.zeros((34, 2))
        p[0], p[6] = (0.0, 0.0), (width, 0.0)  # the outer corners (dlib 48 and 54)
        p[14], p[18] = (width / 2, -aperture / 2), (width / 2, aperture / 2)  # inner lips, middle (62, 66)
        return p

    assert np.allclose(aperture_width(np.stack([mouth(6.0), mouth(1.0, 50.0)])), [[6.0, 1.0], [40.0, 50.0]])
    phones = [Segment(0.0, 0.1, "sil"), Segment(0.1, 0.2, "aa"), Segment(0.2, 0.26, "m"), Segment(0.26, 0.4, "uw")]
    assert phone_centres(phones, 100.0, 40) == {"open vowels": [15], "rounded vowels": [33], "bilabials": [23]}
    assert phone_centres(phones, 25.0, 10)["bilabials"] == [5]  # the same at the video's rate
    stream = np.stack([mouth(8.0 if 10 <= t < 20 else 1.0 if 20 <= t < 26 else 4.0) for t in range(40)])
    got = articulation({"u": stream, "no-phones": stream}, {"u": phones}, 100.0)
    assert got["open vowels"] == pytest.approx(
        {"count": 1, "aperture_px": 8.0, "width_px": 40.0, "ratio": 0.2, "closed_share": 0.0}
    )
    assert got["bilabials"]["ratio"] == pytest.approx(1 / 40) and 1 / 40 < CLOSURE_RATIO
    assert got["bilabials"]["closed_share"] == 1
    lines = table_lines({"reference": got, "empty": articulation({}, {}, 100.0)})
    assert "| reference | 0.200 (8.00) | 0.100 (4.00) | 0.025 (1.00) | 100% | 1 / 1 / 1 |" in lines
    assert "| empty | - | - | - | - | 0 / 0 / 0 |" in lines


def test_bootstrap_phone_frames_add_openings_and_closures_and_change_nothing_when_off(tmp_path):
    """phone_frames (issue 41) adds frames at the centres of open vowels and bilabials; at 0, or with no
    alignment, the landmarked frames (so the model and the track) are those of before, byte for byte."""
    from vsynth.aam.bootstrap import PHONE_CLASSES, bootstrap

    videos, phones = {}, {}
    for u, r in synthetic_renders(3):
        path = tmp_path / f"{u.utt}.mp4"
        encode_video(path, np.stack(r.frames), 25.0)
        videos[u.utt], phones[u.utt] = str(path), u.phones
    members = {p for m in PHONE_CLASSES.values() for p in m}
    centres = {
        (u, int(0.5 * (s.start + s.end) * 25.0)) for u, segs in phones.items() for s in segs if s.symbol in members
    }
    assert centres, "the synthetic sentences have open vowels or bilabials"

    def landmarked(name, **kw):
        out = tmp_path / name
        counts = bootstrap(videos, out, num_frames=4, frame_step=5, max_videos=3, seed=0, **kw)
        return {p.name: p.read_bytes() for p in sorted(out.glob("*.pts"))}, counts

    before, _ = landmarked("before")
    assert len(before) == 4
    assert landmarked("off", phone_frames=0, phones=phones)[0] == before
    assert landmarked("no_alignment", phone_frames=2)[0] == before
    on, counts = landmarked("on", phone_frames=2, phones=phones)
    assert set(before) < set(on) and all(on[k] == v for k, v in before.items())
    added = {(n.rsplit("_", 1)[0], int(n.rsplit("_", 1)[1][:-4])) for n in set(on) - set(before)}
    assert added <= centres and 1 <= len(added) <= 2 * len(PHONE_CLASSES) and counts["landmarked"] == len(on)
    # Again with the same settings: nothing chosen or landmarked; from the earlier dir, the new frames only.
    assert landmarked("on", phone_frames=2, phones=phones)[1] == {
        "annotated": len(on), "selected": 0, "landmarked": 0, "failed": 0}
    assert landmarked("before", phone_frames=2, phones=phones)[1]["landmarked"] == len(added)
    # Annotations it did not choose (a person's) take precedence, as many as num_frames: none are chosen.
    hand = tmp_path / "hand"
    hand.mkdir()
    for name, data in before.items():
        (hand / name).write_bytes(data)
    log = io.StringIO()
    counts = bootstrap(videos, hand, num_frames=4, frame_step=5, max_videos=3, seed=0, log=log, phone_frames=2,
                       phones=phones)
    assert counts == {"annotated": 4, "selected": 0, "landmarked": 0, "failed": 0}
    assert "holds 4 annotations it did not choose" in log.getvalue()


def test_not_a_knot_spline_is_scipys_cubic_spline():
    """The renderer's resampling (vsynth.aam.track.downsample) without scipy.interpolate: the same
    values as scipy's CubicSpline with not-a-knot ends, on uniform and uneven knots."""
    import numpy as np
    from scipy.interpolate import CubicSpline

    from vsynth.aam.track import downsample, not_a_knot_spline

    rng = np.random.default_rng(3)
    for n in (2, 3, 4, 5, 9, 300):
        x = np.cumsum(rng.uniform(0.5, 1.5, n)) if n % 2 else (np.arange(n) + 0.5) / 100
        y = rng.normal(0, 300, (n, 7))
        t = np.sort(rng.uniform(x[0], x[-1], 50))
        t[0], t[-1] = x[0], x[-1]
        assert np.allclose(not_a_knot_spline(x, y, t), CubicSpline(x, y, axis=0)(t), rtol=0, atol=1e-9)
    y = rng.normal(0, 300, (301, 30))
    t_in, t_out = (np.arange(301) + 0.5) / 100, np.clip((np.arange(75) + 0.5) / 25, 0.005, 3.005)
    assert np.allclose(downsample(y, 100, 25, 75), CubicSpline(t_in, y, axis=0)(t_out), rtol=0, atol=1e-9)

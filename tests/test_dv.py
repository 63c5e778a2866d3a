"""Stage 4: gesture segmentation, DV clustering and labelling."""

import dataclasses

import numpy as np
import pytest
from conftest import ROOT

from vsynth.data.ctm import Segment
from vsynth.dv.cluster import resample
from vsynth.dv.learn import in_frames, label_utterances, learn_dvs, load_dv_config, load_dv_model, phone_cooccurrence
from vsynth.dv.segment import boundaries, speed


def piecewise(lengths, dims=5, seed=0):
    """A trajectory of movements between random targets, each with a smooth velocity profile that
    is zero at both ends (the articulators stop, then change direction)."""
    rng = np.random.default_rng(seed)
    points = rng.normal(0, 3, (len(lengths) + 1, dims))
    parts = []
    for i, n in enumerate(lengths):
        t = (1 - np.cos(np.pi * np.arange(n) / n)) / 2
        parts.append(points[i] + t[:, None] * (points[i + 1] - points[i]))
    return np.vstack(parts)


def test_segmentation_finds_the_movement_boundaries():
    lengths = [12, 20, 15, 25, 18, 30]
    traj = piecewise(lengths)
    cuts = cut(traj, signal="speed", num_params=5, smooth=1.0, min_length=4)
    truth = np.cumsum(lengths)[:-1]
    assert cuts[0] == 0 and cuts[-1] == len(traj)
    found = cuts[1:-1]
    assert len(found) == len(truth)
    assert np.abs(found - truth).max() <= 1


def test_minimum_gesture_length_is_enforced():
    traj = piecewise([3, 3, 3, 20, 3, 20])
    cuts = cut(traj, smooth=0.5, min_length=5)
    assert np.diff(cuts).min() >= 5
    with pytest.raises(ValueError, match="unknown segmentation signal"):
        cut(traj, signal="jerk")


def test_parameter_signal():
    t = np.arange(200)
    x = np.sin(2 * np.pi * t / 50)[:, None]  # acceleration changes sign at every zero crossing
    cuts = cut(x, signal="parameter", parameter=0, smooth=0.5, min_length=4)
    assert np.abs(np.diff(cuts[1:-1]) - 25).max() <= 1


def test_resample_keeps_the_ends():
    g = np.arange(7, dtype=float)[:, None] * [1.0, -2.0]
    r = resample(g, 10)
    assert r.shape == (10, 2) and np.allclose(r[0], g[0]) and np.allclose(r[-1], g[-1])


def _corpus(num_utts=30, seed=0):
    rng = np.random.default_rng(seed)
    feats, phones = {}, {}
    for u in range(num_utts):
        lengths = rng.integers(8, 30, 8)
        feats[f"s1-u{u:02d}"] = piecewise(list(lengths), dims=6, seed=seed * 100 + u)
        ends = np.cumsum(lengths) / 100
        starts = np.concatenate([[0], ends[:-1]])
        phones[f"s1-u{u:02d}"] = [Segment(s, e, "aa" if i % 2 else "m") for i, (s, e) in enumerate(zip(starts, ends))]
    return feats, phones


def _config(**changes):
    return dataclasses.replace(load_dv_config(ROOT / "conf/dv.yaml"), **changes)


def cut(feats, **changes):
    """boundaries() with the shipped conf/dv.yaml settings, with changes."""
    c = _config()
    smooth, min_length = in_frames(c, 100.0)
    settings = {"signal": c.signal, "num_params": c.speed_params, "smooth": smooth, "parameter": c.parameter}
    settings["min_length"] = min_length
    return boundaries(feats, **{**settings, **changes})


def test_dvs_are_deterministic_and_label_every_frame(tmp_path):
    feats, phones = _corpus()
    config = _config(num_classes=6, smooth_ms=10, num_params=6, restarts=2)
    m1, ctm1, stats = learn_dvs(feats, phones, config, 100.0, tmp_path / "a")
    m2, ctm2, _ = learn_dvs(feats, phones, config, 100.0, tmp_path / "b")
    assert ctm1 == ctm2 and np.array_equal(m1.centroids, m2.centroids)
    assert (tmp_path / "a" / "dv_model.npz").read_bytes() == (tmp_path / "b" / "dv_model.npz").read_bytes()
    other = dataclasses.replace(config, seed=1)
    _, ctm3, _ = learn_dvs(feats, phones, other, 100.0, tmp_path / "c")
    assert ctm3 != ctm1
    for utt, segs in ctm1.items():
        assert segs[0].start == 0 and segs[-1].end == pytest.approx(len(feats[utt]) / 100)
        assert all(a.end == pytest.approx(b.start) for a, b in zip(segs, segs[1:]))
        assert all(s.symbol.startswith("dv") and 1 <= int(s.symbol[2:]) <= 6 for s in segs)
    assert stats["gestures"] == sum(len(s) for s in ctm1.values())
    assert stats["cluster_size"]["empty"] == 0
    # Labelling the training set again with the saved model gives the training labels.
    again = label_utterances(feats, load_dv_model(tmp_path / "a" / "dv_model.npz"), config, 100.0)
    assert again == ctm1
    assert (tmp_path / "a" / "report.md").read_text().startswith("# Dynamic visemes")


def test_dv_settings_in_ms_are_the_frame_settings_of_before_at_100_fps():
    """conf/dv.yaml's 20 ms smoothing and 40 ms shortest gesture are the 2.0 and 4 frames they were at
    100 fps (the same cuts and DVs), and half of that at 50 fps; the predictor's 40-600 ms DVs are its
    4-60 frames of before."""
    from vsynth.dv.learn import segment_all
    from vsynth.dv.predict import load_predictor_config

    c = _config()
    assert in_frames(c, 100.0) == (2.0, 4) and in_frames(c, 50.0) == (1.0, 2) and in_frames(c, 10.0)[1] == 1
    feats = {f"u{k}": piecewise([14, 9, 22, 11, 17, 8, 25], dims=5, seed=k) for k in range(3)}
    before = {u: boundaries(m, c.signal, c.speed_params, 2.0, c.parameter, 4) for u, m in feats.items()}
    now = segment_all(feats, c, 100.0)
    assert all(np.array_equal(before[u], now[u]) for u in feats)
    assert load_predictor_config(ROOT / "conf/dvpred.yaml", c.min_length_ms).frames(100.0) == (4, 60)


def test_too_few_gestures_for_the_classes(tmp_path):
    feats, phones = _corpus(num_utts=2)
    with pytest.raises(ValueError, match="cannot make 160 dynamic visemes from"):
        learn_dvs(feats, phones, _config(num_classes=160, num_params=6), 100.0, tmp_path)


def test_phone_cooccurrence_full_and_partial():
    where = [("u", 0, 30), ("u", 30, 60)]
    phones = {"u": [Segment(0.0, 0.1, "m"), Segment(0.1, 0.4, "aa"), Segment(0.4, 0.6, "p")]}
    full, partial, per = phone_cooccurrence(where, np.array([0, 1]), phones, 100.0, 2)
    assert full[0] == {"m": 1} and partial[0] == {"aa": 1}
    assert full[1] == {"p": 1} and partial[1] == {"aa": 1}
    assert list(per) == [2, 2]


def test_each_boundary_sits_at_a_speed_minimum():
    for seed in range(4):
        traj = piecewise([14, 9, 22, 11, 17, 8, 25], dims=5, seed=seed)
        s = speed(traj, 5, 1.0)
        cuts = cut(traj, smooth=1.0, min_length=4)[1:-1]
        assert len(cuts) >= 4
        assert all(s[c] <= s[c - 1] and s[c] <= s[c + 1] for c in cuts), (seed, cuts)


def test_speed_is_the_smoothed_norm_of_the_velocity():
    from scipy.ndimage import gaussian_filter1d

    traj = piecewise([10, 15, 12], dims=4, seed=2)
    raw = np.sqrt((np.gradient(traj[:, :3], axis=0) ** 2).sum(1))
    assert np.allclose(speed(traj, 3, 0.0), raw)
    assert np.allclose(speed(traj, 3, 1.5), gaussian_filter1d(raw, 1.5))


def test_boundaries_of_fixed_trajectories_are_pinned():
    """Today's cuts on fixed inputs: short gestures merged (keeping the slower frame), the ends
    kept clear by min_length. A change of the rule must change this test deliberately."""
    traj = piecewise([9, 4, 3, 12, 5, 16, 3, 10], dims=3, seed=4)
    assert cut(traj, smooth=1.0, min_length=4).tolist() == [0, 8, 12, 18, 27, 35, 47, 53, 62]
    assert cut(traj, smooth=0.0, min_length=3).tolist() == [0, 8, 13, 17, 27, 34, 48, 53, 62]
    x = np.sin(2 * np.pi * np.arange(120) / 37)[:, None] + 0.01 * np.arange(120)[:, None]
    assert cut(x, signal="parameter", smooth=1.0, min_length=4).tolist() == [0, 19, 38, 56, 74, 93, 111, 120]
    # Boundaries closer than min_length: the one where the articulators move slowest is kept.
    t = np.arange(90)
    wobble = (np.sin(2 * np.pi * t / 7) * (1 + 0.5 * np.sin(2 * np.pi * t / 41)))[:, None]
    assert cut(wobble, signal="parameter", smooth=0.0, min_length=5).tolist() == [0, 8, 36, 43, 50, 78, 85, 90]
    short = piecewise([9, 2, 2, 9, 3, 2, 10, 2, 9], dims=3, seed=6)
    assert cut(short, smooth=0.0, min_length=4).tolist() == [0, 8, 14, 21, 28, 36, 40, 48]
    for bad in ("jerk", "zzz", "a"):  # not a prefix or ordering of a known name
        with pytest.raises(ValueError, match="unknown segmentation signal"):
            cut(traj, signal=bad)


def test_kmeans_seeding_is_scipys_kmeans_plus_plus():
    """The incremental k-means++ picks the centroids scipy's kmeans2(minit="++") picks from the
    same generator (one Lloyd step from each gives the same centroids), and a restart gives its
    clusters."""
    from scipy.cluster.vq import kmeans2

    from vsynth.utils.kmeans import kmeans, kmeans_pp

    x = np.random.default_rng(5).normal(size=(400, 6))
    x[:100] += 4.0  # uneven clusters, so that the picks depend on the distances
    one_d = np.random.default_rng(6).normal(size=50)
    for data, k in ((x, 9), (one_d, 4)):
        for seed in (0, 1, 2):
            ours = kmeans_pp(data, k, np.random.default_rng([seed, 0]))
            step, _ = kmeans2(data, ours, iter=1, minit="matrix")
            theirs, _ = kmeans2(data, k, iter=1, minit="++", seed=np.random.default_rng([seed, 0]))
            assert np.array_equal(step, theirs)
            points = data.reshape(len(data), -1)
            assert all((points == c).all(1).any() for c in ours.reshape(k, -1))  # each a data point
    centroids, labels, _ = kmeans(x, 9, 3, restarts=1)
    ref_c, ref_l = kmeans2(x, 9, iter=50, minit="++", seed=np.random.default_rng([3, 0]))
    assert np.array_equal(centroids, ref_c) and np.array_equal(labels, ref_l)


def test_kmeans_restarts_in_parallel_give_the_same_clusters():
    from vsynth.utils.kmeans import kmeans

    x = np.random.default_rng(0).normal(size=(600, 8))
    one, two = kmeans(x, 7, 3, restarts=3), kmeans(x, 7, 3, restarts=3, jobs=2)
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1]) and one[2] == two[2]
    assert one[2] <= kmeans(x, 7, 3, restarts=1)[2]  # the best of the restarts, run 0 among them

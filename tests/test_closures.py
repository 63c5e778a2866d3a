"""The bilabial closure filter (src/vsynth/aam/closures.py): its blend against hand-computed values,
the gate's fit, the phones read back off the network's inputs, saving and loading."""

import numpy as np
import pytest

from vsynth.aam.closures import (
    FEATURE_NAMES,
    Closures,
    ClosureSettings,
    fit,
    fit_logistic,
    phones_from_compact,
    token_features,
)
from vsynth.data.ctm import Segment

RATE = 100.0


def _filter(beta0: float, threshold=0.5, weight=1.0, width=0.3, commit=1.0, target=(-1.0, 0.0)) -> Closures:
    """A filter whose gate gives every bilabial the probability sigmoid(beta0)."""
    n = len(FEATURE_NAMES)
    beta = np.zeros(n + 1)
    beta[0] = beta0
    return Closures(ClosureSettings(threshold, weight, width, commit), np.zeros(n), np.ones(n), beta,
                    np.array(target), True, {})


def _phones():
    return [Segment(0.0, 0.10, "sil"), Segment(0.10, 0.20, "p"), Segment(0.20, 0.40, "aa"), Segment(0.40, 0.50, "sil")]


def test_token_features_name_the_phone_its_neighbours_and_its_duration():
    ph = _phones()
    f = dict(zip(FEATURE_NAMES, token_features(ph, 1)))
    assert f["is_p"] == 1 and f["is_b"] == f["is_m"] == 0
    assert f["before_sil"] == 1 and f["before_edge"] == f["before_vowel"] == f["before_cons"] == 0
    assert f["after_vowel"] == 1 and sum(f[f"after_{k}"] for k in ("edge", "sil", "cons")) == 0
    assert f["duration_s"] == pytest.approx(0.1)
    edge = dict(zip(FEATURE_NAMES, token_features([Segment(0, 0.1, "m"), Segment(0.1, 0.2, "n")], 0)))
    assert edge["before_edge"] == 1 and edge["after_cons"] == 1


def test_a_closing_bilabial_reaches_the_target_at_its_centre_by_hand():
    # 50 frames, the second coefficient a ramp; /p/ from 0.10 to 0.20 s: centre 15, sigma 0.3 * 10 = 3 frames
    aam = np.column_stack([np.full(50, 2.0), np.arange(50) / 10.0]).astype(np.float32)
    out = _filter(beta0=2.0).apply(aam, _phones(), RATE)  # p = 0.88 >= 0.5: closes
    goal = np.array([-1.0, 0.0]) + aam.astype(float).mean(0)  # relative target + the utterance's mean
    here = aam[15].astype(float)
    for t in (15, 12, 20, 40):
        g = np.exp(-0.5 * ((t - 15.0) / 3.0) ** 2)
        assert np.allclose(out[t], aam[t] + g * (goal - here), atol=1e-6), t
    assert np.allclose(out[15], goal, atol=1e-6)  # weight 1: all the way at the centre
    assert out.dtype == np.float32 and np.allclose(out[:3], aam[:3], atol=1e-4)  # 5 sigma away: as it was


def test_an_open_bilabial_moves_away_from_the_closure_by_p_over_1_minus_p():
    aam = np.column_stack([np.full(50, 2.0), np.zeros(50)])
    p = 1 / (1 + np.exp(1.0))  # beta0 = -1: p = 0.269 < 0.5, left open
    out = _filter(beta0=-1.0).apply(aam, _phones(), RATE)
    goal = np.array([-1.0, 0.0]) + aam.mean(0)
    assert np.allclose(out[15], aam[15] + p / (1 - p) * (aam[15] - goal))  # the mixture's open component
    assert out[15, 0] > aam[15, 0]  # away from the closure (its first coefficient below)
    assert np.array_equal(_filter(beta0=-1.0, commit=0.0).apply(aam, _phones(), RATE), aam)


def test_the_filter_leaves_what_has_no_bilabial_and_an_off_filter_leaves_everything():
    aam = np.random.default_rng(0).normal(size=(50, 2))
    no_bilabial = [Segment(0, 0.2, "sil"), Segment(0.2, 0.5, "aa")]
    assert _filter(2.0).apply(aam, no_bilabial, RATE) is aam
    off = _filter(2.0)
    off.enabled = False
    assert off.apply(aam, _phones(), RATE) is aam


def test_the_gate_learns_which_bilabials_close():
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.integers(0, 2, 400), rng.normal(size=400)]).astype(float)
    y = (x[:, 0] == 1).astype(float)  # the first input decides
    mu, sd, beta = fit_logistic(x, y)
    p = 1 / (1 + np.exp(-(beta[0] + ((np.array([[1, 0.0], [0, 0.0]]) - mu) / sd) @ beta[1:])))
    assert p[0] > 0.9 and p[1] < 0.1
    assert abs(beta[2]) < 0.2 * abs(beta[1])  # the noise input barely counts


def _toy_training(closing: set):
    """Tracks whose first coefficient is the aperture (the 'landmarks' map it so): each utterance
    sil p aa sil or sil b aa sil; the lips shut inside the phones of ``closing``."""
    tracks, phones = {}, {}
    for k in range(40):
        bil = "p" if k % 2 else "b"
        ph = [Segment(0, 0.1, "sil"), Segment(0.1, 0.2, bil), Segment(0.2, 0.4, "aa"), Segment(0.4, 0.5, "sil")]
        m = np.full((50, 3), 0.3)
        m[:, 1] = k / 40
        if bil in closing:
            m[12:18, 0] = 0.0
        tracks[f"u{k:02d}"], phones[f"u{k:02d}"] = m, ph
    return tracks, phones


def test_fit_on_toy_tracks_closes_the_p_and_leaves_the_b(monkeypatch):
    import vsynth.aam.closures as cl

    # the aperture of the toy 'landmarks' is the first coefficient itself, the width 1
    monkeypatch.setattr(cl, "aperture_width", lambda pts: (np.asarray(pts)[..., 0, 0], np.ones(len(pts))))
    tracks, phones = _toy_training({"p"})
    model = fit(tracks, phones, lambda c: np.asarray(c)[:, None, :2], RATE, ClosureSettings(0.5, 1.0, 0.3, 1.0))
    assert model.enabled and model.summary["bilabials"] == 40 and model.summary["closed"] == 20
    assert model.summary["precision"] == 1.0 and model.summary["recall"] == 1.0
    assert model.positions[1] == pytest.approx(2.5 / 10)  # shut from frame 12 in 10-20: the first minimum
    # the target: the closed frames' offset from their utterance's mean
    assert model.target[0] == pytest.approx(0.0 - np.mean([t[:, 0].mean() for u, t in tracks.items()
                                                           if phones[u][1].symbol == "p"]))
    syn = np.full((50, 3), 0.3)
    p_out = model.apply(syn, phones["u01"], RATE)
    b_out = model.apply(syn, phones["u00"], RATE)
    assert p_out[15, 0] < 0.05 < 0.3 <= b_out[15, 0]  # the /p/ shuts, the /b/ opens a little more
    none = fit(*_toy_training(set()), lambda c: np.asarray(c)[:, None, :2], RATE, ClosureSettings(0.5, 1, 0.3, 1))
    assert not none.enabled and "0 of 40" in none.summary["off"]
    assert none.apply(syn, phones["u01"], RATE) is syn
    every = fit(*_toy_training({"p", "b"}), lambda c: np.asarray(c)[:, None, :2], RATE, ClosureSettings(0.5, 1, 0.3, 1))
    assert every.enabled and "constant" in every.summary["gate"] and every.summary["recall"] == 1.0
    assert every.apply(syn, phones["u00"], RATE)[15, 0] < 0.05  # every bilabial closes, the /b/ too


def test_learnt_position_centres_the_blend_where_training_closed(tmp_path):
    from vsynth.aam.closures import load_settings
    from vsynth.utils.config import ConfigError

    aam = np.column_stack([np.full(50, 2.0), np.arange(50) / 10.0])
    f = _filter(beta0=2.0)
    f.settings.position, f.positions = "learnt", (0.2, 0.8)
    ph = [Segment(0.0, 0.30, "p"), Segment(0.30, 0.40, "aa"), Segment(0.40, 0.50, "sil")]  # a first phone
    out = f.apply(aam, ph, RATE)
    goal = np.array([-1.0, 0.0]) + aam.mean(0)
    assert np.allclose(out[6], goal)  # 0.2 of the way into 0-30: frame 6, all the way to the target
    assert f.centre(_phones(), 1) == pytest.approx(0.10 + 0.8 * 0.10)  # not a first phone: the other share
    (tmp_path / "c.yaml").write_text("threshold: 0.3\nweight: 1\nwidth: 0.3\ncommit: 1\nposition: middle\n")
    with pytest.raises(ConfigError, match="c.yaml: setting 'position'"):
        load_settings(tmp_path / "c.yaml")


def test_saved_and_loaded_the_filter_is_the_same(tmp_path):
    model = _filter(beta0=0.7, threshold=0.4)
    model.summary, model.positions = {"closed": 3}, (0.15, 0.4)
    model.save(tmp_path / "closures.npz")
    back = Closures.load(tmp_path / "closures.npz")
    assert back.settings == model.settings and back.summary == {"closed": 3} and back.enabled
    assert back.positions == (0.15, 0.4)
    aam = np.random.default_rng(2).normal(size=(50, 2))
    assert np.array_equal(back.apply(aam, _phones(), RATE), model.apply(aam, _phones(), RATE))


def test_the_phones_read_off_the_network_inputs_are_the_labels_phones():
    from vsynth.features.frames import compact_features
    from vsynth.labels.context import StressLexicon, build_structure

    phones = [Segment(0.0, 0.12, "sil"), Segment(0.12, 0.2, "m"), Segment(0.2, 0.3, "m"), Segment(0.3, 0.45, "aa"),
              Segment(0.45, 0.5, "p"), Segment(0.5, 0.6, "sil")]
    words = [Segment(0.12, 0.2, "um"), Segment(0.2, 0.5, "map")]
    st = build_structure("u", phones, words, ["um", "map"], StressLexicon())
    c = compact_features(st, 60, {}, RATE)
    back = phones_from_compact(c.ids, c.numerics, RATE)
    # two /m/ in a row stay two phones
    assert [(s.symbol, round(s.start, 2), round(s.end, 2)) for s in back] == \
        [(s.symbol, s.start, s.end) for s in phones]

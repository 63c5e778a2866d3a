"""Stage 5, the DV predictor: the semi-Markov decoder, a planted phone->DV mapping learnt on
synthetic utterances with its boundaries recovered, the scores, and its failures."""

import random

import numpy as np
import pytest
from conftest import ROOT

from vsynth.data.ctm import Segment
from vsynth.dnn.systems import system_groups
from vsynth.dv import predict as P
from vsynth.labels.context import StressLexicon, build_structure
from vsynth.synthetic.text import Lexicon, assign_durations, make_sentences

VOWELS = {"aa", "ae", "ah", "ao", "aw", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"}


def _config(**kw):
    c = P.load_predictor_config(ROOT / "conf/dvpred.yaml", 40.0)
    c.hidden_units, c.hidden_layers, c.epochs, c.dropout, c.batch_size, c.folds = 64, 1, 12, 0.0, 64, 2
    c.prior_scale, c.duration_weight, c.transition_weight, c.segment_bonus = [1.0], [0.5], [0.0], [0.0]
    c.min_ms, c.max_ms = 20, 800  # 2 and 80 frames at 100 fps
    for k, v in kw.items():
        setattr(c, k, v)
    return c


def _planted(num_utts=60, seed=3):
    """Synthetic utterances and a planted many-to-many DV tier: each consonant (and silence) is one DV
    named after it; each vowel is two DVs, its first and second half, so DVs also start and end
    inside phones."""
    lex, stress = Lexicon(), StressLexicon()
    rng = random.Random(seed)
    structures, dvs, names = {}, {}, set()
    for u in make_sentences(num_utts, seed, lex, pause_probability=0.0, utt_prefix="syn-u"):
        assign_durations(u, rng, jitter=0.15)
        st = build_structure(u.utt, u.phones, u.word_segments, u.text.split(), stress)
        segs = []
        for p in u.phones:
            s, e = int(round(p.start * 100)), int(round(p.end * 100))
            if p.symbol in VOWELS and e - s >= 6:
                m = (s + e) // 2
                segs += [(s, m, f"{p.symbol}1"), (m, e, f"{p.symbol}2")]
            else:
                segs.append((s, e, p.symbol))
        dvs[u.utt] = [Segment(s / 100, e / 100, n) for s, e, n in segs]
        names.update(n for _, _, n in segs)
        structures[u.utt] = st
    return structures, dvs, sorted(names)


def _rename(dvs, names):
    """DV CTMs in the predictor's symbols (dv001, ...)."""
    from vsynth.dv.learn import dv_symbol

    index = {n: dv_symbol(i) for i, n in enumerate(names)}
    return {u: [Segment(s.start, s.end, index[s.symbol]) for s in segs] for u, segs in dvs.items()}


def test_decoder_finds_the_segmentation_its_scores_prefer():
    """One-hot-ish posteriors over 3 DVs in runs of 5, 7 and 4 frames: the decoder returns those runs."""
    truth = [0] * 5 + [2] * 7 + [1] * 4
    post = np.full((len(truth), 3), np.log(0.05))
    post[np.arange(len(truth)), truth] = np.log(0.9)
    stats = P.DecoderStats(
        np.log(np.full(3, 1 / 3)), np.log(np.full(3, 5.0)), np.full(3, 0.5), np.log(np.full((4, 3), 1 / 3))
    )
    path = P.decode(post, stats, 2, 20, 1.0, 1.0, 1.0)
    assert path == [(0, 5, 0), (5, 12, 2), (12, 16, 1)]
    # With a strong duration model that allows only 8 frames, the path changes: durations matter.
    stats8 = P.DecoderStats(stats.log_prior, np.log(np.full(3, 8.0)), np.full(3, 0.01), stats.log_bigram)
    assert [e - s for s, e, _ in P.decode(post, stats8, 2, 20, 1.0, 20.0, 1.0)] == [8, 8]


def _brute_force_search(cum, dur, trans, start):
    """The semi-Markov search written plainly over every (t, j, d) and (t, j, i), -inf included:
    the definition that the compiled decoder's reordered loops must reproduce, ties and all."""
    t_max, n = cum.shape[0] - 1, cum.shape[1]
    alpha = np.full((t_max + 1, n), -np.inf)
    back_d = np.zeros((t_max + 1, n), np.int64)
    back_i = np.full((t_max + 1, n), -1, np.int64)
    into, into_i = np.full((t_max + 1, n), -np.inf), np.full((t_max + 1, n), -1, np.int64)
    into[0] = start
    for t in range(1, t_max + 1):
        for j in range(n):
            best, bd = -np.inf, 0
            for d in range(1, min(dur.shape[1] - 1, t) + 1):
                v = into[t - d, j] + dur[j, d] + cum[t, j] - cum[t - d, j]
                if v > best:
                    best, bd = v, d
            alpha[t, j], back_d[t, j] = best, bd
            back_i[t, j] = into_i[t - bd, j] if bd > 0 else -1
        if t < t_max:
            for j in range(n):
                best, bi = -np.inf, -1
                for i in range(n):
                    if alpha[t, i] + trans[i, j] > best:
                        best, bi = alpha[t, i] + trans[i, j], i
                into[t, j], into_i[t, j] = best, bi
    return alpha, back_d, back_i


def test_decoder_search_is_the_plain_semi_markov_search():
    """The compiled search (rows laid out for its inner loops, -inf entries and impossible durations
    skipped) gives the plain search's scores and back-pointers exactly, ties included: scores
    rounded to a coarse grid make ties common, and some DVs never start or last."""
    rng = np.random.default_rng(5)
    for trial in range(6):
        t, n, d_max = 40 + 7 * trial, 6, 12
        cum = np.vstack([np.zeros((1, n)), np.cumsum(np.round(rng.normal(size=(t, n)), 0), 0)])
        dur = np.round(rng.normal(size=(n, d_max + 1)), 0)
        dur[:, : 2 + trial % 3] = -np.inf  # a minimum duration
        dur[trial % n, 9:] = -np.inf
        dur[(trial + 1) % n] = -np.inf  # a DV that never occurred in training
        trans = np.round(rng.normal(size=(n, n)), 0)
        start = np.round(rng.normal(size=n), 0)
        start[(trial + 1) % n] = -np.inf
        got = P.search(cum, dur, trans, start)
        want = _brute_force_search(cum, dur, trans, start)
        for g, w in zip(got, want):
            assert np.array_equal(g, w), trial


def test_decoder_names_the_utterance_with_no_dv_path():
    post = np.log(np.full((3, 2), 0.5))
    stats = P.DecoderStats(np.log([0.5, 0.5]), np.log([5.0, 5.0]), np.array([0.3, 0.3]), np.log(np.full((3, 2), 0.5)))
    with pytest.raises(P.NoDvPathError, match="utterance s1-short: no DV sequence covers its 3 frames"):
        P.decode(post, stats, 4, 20, 1.0, 1.0, 1.0, utt="s1-short")


def test_predictor_learns_a_planted_mapping_and_its_boundaries():
    structures, dvs, names = _planted()
    dvs = _rename(dvs, names)
    utts = sorted(structures)
    train, held = utts[:45], utts[45:]
    system = system_groups(str(ROOT / "conf/features"), "D")
    from vsynth.dv.learn import dv_symbol

    symbols = [dv_symbol(i) for i in range(len(names))]
    predictor = P.fit(_config(), system, {u: structures[u] for u in train}, dvs, symbols, 100.0, log=lambda m: None)
    pred, bad = predictor.predict({u: structures[u] for u in held})
    assert not bad and sorted(pred) == held
    scores = P.compare({u: dvs[u] for u in held}, pred, 100.0, tolerance_s=0.01)  # within one frame
    assert scores["frame_accuracy"] > 0.9, scores
    assert scores["boundary_recall"] > 0.9 and scores["boundary_precision"] > 0.9, scores
    # DVs that start inside a vowel are found there, not at the phone boundary.
    inside = [
        (s.start, u)
        for u in held
        for s in dvs[u][1:]
        if not any(abs(p.start - s.start) < 1e-9 for p in structures[u].phones)
    ]
    assert inside
    found = sum(any(abs(q.start - t) <= 0.011 for q in pred[u]) for t, u in inside)
    assert found / len(inside) > 0.9
    # The trivial baseline (one DV per phone) cannot split a vowel: it scores lower.
    table = P.phone_baseline({u: structures[u] for u in train}, dvs, 100.0)
    base = {u: P.baseline_segments(structures[u], table) for u in held}
    assert P.compare({u: dvs[u] for u in held}, base, 100.0)["frame_accuracy"] < scores["frame_accuracy"]


def test_jackknife_predicts_every_training_utterance_from_the_other_folds():
    structures, dvs, names = _planted(num_utts=24, seed=5)
    dvs = _rename(dvs, names)
    system = system_groups(str(ROOT / "conf/features"), "D")
    from vsynth.dv.learn import dv_symbol

    symbols = [dv_symbol(i) for i in range(len(names))]
    seen = []

    def log(msg):
        seen.append(msg)

    config = _config(epochs=2)
    out, bad = P.jackknife(
        config,
        system,
        structures,
        dvs,
        symbols,
        100.0,
        {"prior_scale": 1.0, "duration_weight": 0.5, "transition_weight": 0.0, "segment_bonus": 0.0},
        log,
    )
    assert sorted(out) == sorted(structures) and not bad
    assert sum("jackknife fold" in m for m in seen) == 2
    assert all("training on 12, predicting 12" in m for m in seen if "jackknife fold" in m)


def test_compare_counts_frames_boundaries_and_rates():
    ref = {"u": [Segment(0, 0.1, "a"), Segment(0.1, 0.3, "b"), Segment(0.3, 0.4, "c")]}
    hyp = {"u": [Segment(0, 0.12, "a"), Segment(0.12, 0.4, "b")]}
    s = P.compare(ref, hyp, 100.0, tolerance_s=0.02)
    assert s["frame_accuracy"] == pytest.approx((10 + 18) / 40)  # a on 0-9, b on 12-29
    assert s["boundary_precision"] == 1.0 and s["boundary_recall"] == 0.5
    assert s["dvs_per_second_oracle"] == pytest.approx(7.5) and s["dvs_per_second_predicted"] == pytest.approx(5.0)

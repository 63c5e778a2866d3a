"""The HSMM baseline (stages 8-9): inference against brute force, training on a planted source, MDL
clustering, generation, and the errors bad input gets."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from vsynth.hsmm.core import forward_backward, viterbi
from vsynth.hsmm.model import (
    HsmmConfig,
    Utt,
    check_questions,
    fit_durations,
    generate,
    read_label_dir,
    train,
    usable_questions,
)
from vsynth.hsmm.tree import build_tree
from vsynth.labels.questions import QuestionFileError
from vsynth.phones import PHONES

ROOT = Path(__file__).resolve().parents[1]
QUESTIONS = ROOT / "conf/questions/questions_vsynth.hed"


def _brute_force(logb, off, lo, hi, num_frames, dmean, dvar):
    """Every segmentation of the frames into the states, enumerated."""
    n = len(lo)

    def dur(d, s):
        return -0.5 * (math.log(2 * math.pi * dvar[s]) + (d - dmean[s]) ** 2 / dvar[s])

    segs = []
    for cuts in itertools.combinations(range(1, num_frames), n - 1):
        ends = list(cuts) + [num_frames]
        starts = [0] + list(cuts)
        if all(lo[s] <= starts[s] and ends[s] <= hi[s] for s in range(n)):
            lp = sum(
                dur(ends[s] - starts[s], s) + sum(logb[off[s] + t - lo[s]] for t in range(starts[s], ends[s]))
                for s in range(n)
            )
            segs.append((lp, starts, ends))
    lps = np.array([x[0] for x in segs])
    total = np.logaddexp.reduce(lps)
    gamma = np.zeros((n, num_frames))
    ed = np.zeros(n)
    for lp, st, en in segs:
        w = math.exp(lp - total)
        for s in range(n):
            gamma[s, st[s] : en[s]] += w
            ed[s] += w * (en[s] - st[s])
    best = segs[int(lps.argmax())]
    return total, gamma, ed, best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_backward_agrees_with_brute_force_enumeration(seed):
    rng = np.random.default_rng(seed)
    num_frames = 9
    lo = np.array([0, 0, 2, 3])  # windows that constrain the search, as the phone margins do
    hi = np.array([5, 7, 8, 9])
    widths = hi - lo
    off = np.concatenate([[0], np.cumsum(widths)[:-1]])
    logb = rng.normal(size=widths.sum()) * 2
    dmean = rng.uniform(1, 4, size=4)
    dvar = rng.uniform(0.3, 3, size=4)
    total, gamma, ed, best = _brute_force(logb, off, lo, hi, num_frames, dmean, dvar)
    logp, g, e1, _ = forward_backward(logb, off, lo, hi, num_frames, dmean, dvar)
    assert logp == pytest.approx(total, abs=1e-9)
    full = np.zeros_like(gamma)
    for s in range(4):
        full[s, lo[s] : hi[s]] = g[off[s] : off[s] + widths[s]]
    assert np.allclose(full, gamma, atol=1e-12) and np.allclose(full.sum(0), 1.0)
    assert np.allclose(e1, ed, atol=1e-12)
    vp, ends = viterbi(logb, off, lo, hi, num_frames, dmean, dvar)
    assert vp == pytest.approx(best[0], abs=1e-9) and list(ends) == best[2]
    # No segmentation fits: the last state's window ends before the utterance does.
    bad_hi = hi.copy()
    bad_hi[-1] = 8
    assert forward_backward(logb, off, lo, bad_hi, num_frames, dmean, dvar)[0] <= -1e299


def _label(left: str, phone: str, right: str) -> str:
    return (
        f"x^{left}-{phone}+{right}=x@1_1/A:x^x-x+x=x@x/B:1-1@1-1&1-10/C:1@1-10/D:10-10@1-1/E:10-10-1"
        if phone != "sil"
        else f"x^{left}-{phone}+{right}=x@x_x/A:x^x-x+x=x@x/B:x-x@x-x&x-x/C:x@x-x/D:x-x@x-x/E:10-10-1"
    )


PLANTED = {  # phone -> (state means (5, 3) in the statics, state duration means (5,))
    "aa": (np.array([[0, 0, 0], [2, 1, 0], [4, 2, 1], [2, 3, 2], [0, 1, 3]], float), np.array([2, 4, 6, 3, 2.0])),
    "m": (
        np.array([[-3, 0, 1], [-5, -2, 1], [-6, -4, 0], [-5, -2, -1], [-3, 0, -2]], float),
        np.array([3, 2, 5, 4, 3.0]),
    ),
}


def _planted_corpus(num_utts: int, seed: int, noise: float = 0.1):
    """Utterances of alternating /aa/ and /m/ whose five states emit the planted means (plus noise)
    for durations drawn around the planted ones: the source the HSMM describes, each frame's
    9-D vector drawn from its state's Gaussian (the statics' means planted, the others zero)."""
    rng = np.random.default_rng(seed)
    utts = []
    for k in range(num_utts):
        seq = ["aa", "m"] * 5
        frames, starts, ends, ctx = [], [], [], []
        t = 0
        for i, p in enumerate(seq):
            means, durs = PLANTED[p]
            starts.append(t)
            for s in range(5):
                d = max(1, int(round(rng.normal(durs[s], 0.7))))
                frames.append(np.hstack([means[s], [0.0] * 6]) + noise * rng.normal(size=(d, 9)))
                t += d
            ends.append(t)
            left = seq[i - 1] if i else "x"
            right = seq[i + 1] if i + 1 < len(seq) else "x"
            ctx.append(_label(left, p, right))
        x = np.concatenate(frames)
        utts.append(
            Utt(f"u{k:03d}", ctx, np.array([PHONES.index(p) for p in seq]), np.array(starts), np.array(ends), x)
        )
    return utts


def _config(**kw) -> HsmmConfig:
    base = dict(
        num_states=5,
        frame_rate=100,
        boundary_margin=3,
        init_passes=2,
        embedded_passes=3,
        tied_passes=2,
        mdl_factor=1.0,
        min_occupancy=5.0,
        min_duration_occupancy=3.0,
        var_floor=1e-4,
        duration_var_floor=0.1,
        gv=False,
        tolerance=5,
    )
    base.update(kw)
    return HsmmConfig(**base)


@pytest.fixture(scope="module")
def planted_model():
    utts = _planted_corpus(30, 0)
    messages = []
    model, report = train(utts, _config(), QUESTIONS, log=messages.append, progress=False)
    return model, report, messages


def test_training_recovers_the_planted_means_and_durations(planted_model):
    model, report, messages = planted_model
    for phone, (means, durs) in PLANTED.items():
        states, dleaf = model.leaves([_label("m" if phone == "aa" else "aa", phone, "x")])
        got = model.means[states[0], :3]
        assert np.abs(got - means).max() < 0.1, (phone, got)
        assert np.abs(model.dur_means[dleaf[0]] - durs).max() < 0.4, (phone, model.dur_means[dleaf[0]])
    lls = [h["loglik_per_frame"] for h in report["history"] if h["stage"] != "monophone init (Viterbi)"]
    assert all(b >= a - 1e-6 for a, b in zip(lls, lls[1:])), lls  # the likelihood rises across passes
    assert report["leaves"]["duration"] >= 2 and report["total_state_leaves"] >= 10


def test_a_state_with_no_data_is_floored_and_reported_not_nan(planted_model):
    model, report, messages = planted_model
    assert "b[2]" in report["monophone_states_without_data"]  # /b/ never occurs
    assert any("states with no data keep their previous (floored) parameters" in m for m in messages)
    for arr in (model.means, model.variances, model.dur_means, model.dur_vars):
        assert np.isfinite(arr).all()
    assert (model.variances > 0).all() and (model.dur_vars > 0).all()
    # A context never seen in training falls to a leaf: a finite trajectory.
    statics, durs = generate(model, [_label("x", "sil", "b"), _label("sil", "b", "x")], np.array([6, 7]))
    assert statics.shape == (13, 3) and np.isfinite(statics).all() and list(durs) == [6, 7]


def test_mdl_splits_on_a_question_that_separates_and_stops_on_one_that_does_not():
    rng = np.random.default_rng(0)
    n, dim = 40, 3
    group = np.arange(n) % 2 == 0  # question 0: the planted split; question 1: unrelated to the data
    noise_q = rng.random(n) < 0.5
    answers = np.stack([group, noise_q], 1)

    def stats(shift):
        occ = np.full(n, 50.0)
        s1 = np.zeros((n, dim))
        s2 = np.zeros((n, dim))
        for i in range(n):
            x = rng.normal(size=(50, dim)) + (shift if group[i] else 0.0)
            s1[i], s2[i] = x.sum(0), (x * x).sum(0)
        return occ, s1, s2

    tree, leaves, summary = build_tree(answers, *stats(1.5), np.full(dim, 1e-4))
    assert tree.num_leaves == 2 and tree.question[0] == 0
    assert np.array_equal(leaves == leaves[0], group == group[0])
    tree, leaves, summary = build_tree(answers, *stats(0.0), np.full(dim, 1e-4))
    assert tree.num_leaves == 1 and summary.splits == 0
    # A minimum occupancy above a side's occupancy forbids the split.
    tree, _, _ = build_tree(answers, *stats(1.5), np.full(dim, 1e-4), min_occupancy=1001.0)
    assert tree.num_leaves == 1


@pytest.mark.parametrize("total", [1, 3, 5, 7, 23, 200])
def test_fitted_durations_sum_to_the_given_phone_duration(total):
    mean = np.array([2.0, 5.0, 9.0, 4.0, 1.5])
    var = np.array([1.0, 4.0, 9.0, 2.0, 0.5])
    d = fit_durations(mean, var, total)
    assert d.sum() == total and (d >= (1 if total >= 5 else 0)).all()
    if total == 200:  # stretched states follow their variances: the most variable takes the most
        assert d.argmax() == 2
    assert list(fit_durations(mean, var, None)) == [2, 5, 9, 4, 2]


def test_generation_with_given_phone_durations_respects_them(planted_model):
    model, _, _ = planted_model
    utt = _planted_corpus(1, 5)[0]
    frames = utt.ends - utt.starts
    statics, durs = generate(model, utt.contexts, frames)
    assert list(durs) == list(frames) and len(statics) == frames.sum()
    own, own_durs = generate(model, utt.contexts, None)
    assert len(own) == own_durs.sum() and list(own_durs) != list(frames)
    # The trajectory follows the planted means where the timing is the source's.
    ref = utt.obs[:, :3]  # the statics' planted means plus noise
    assert np.corrcoef(statics[:, 0], ref[:, 0])[0, 1] > 0.9


def _write_labels(tmp_path: Path, lines: list[str]) -> Path:
    d = tmp_path / "labels"
    (d / "lab").mkdir(parents=True)
    path = d / "lab" / "s1-bad.lab"
    path.write_text("\n".join(lines) + "\n")
    (d / "labels.scp").write_text(f"s1-bad {path}\n")
    return d


def test_a_label_file_whose_contexts_do_not_parse_is_named(tmp_path):
    d = _write_labels(tmp_path, ["0 100000 x^x-sil+b=ih@x_x/A:x^x-x+x=x@x/B:x-x", "100000 200000 garbage"])
    utts, bad = read_label_dir(d, 100)
    assert not utts and len(bad) == 1
    assert str(d / "lab/s1-bad.lab") in bad[0] and "s1-bad" in bad[0] and ":1:" in bad[0], bad


def test_a_question_that_matches_nothing_is_an_error_naming_the_file(tmp_path):
    hed = tmp_path / "q.hed"
    hed.write_text('QS "C-aa" {*-aa+*}\nQS "C-zh" {*-zh+*}\nQS "C-AA" {*-AA+*}\n')
    questions, dv = usable_questions(hed)
    contexts = [_label("x", "aa", "m"), _label("aa", "m", "x")]
    with pytest.raises(QuestionFileError, match=r"q\.hed: question C-AA \{\*-AA\+\*\} matches no label"):
        check_questions(questions, contexts, hed)
    # A phone the training data lacks is a question about a label that can exist: kept.
    answers = check_questions(questions[:2], contexts, hed)
    assert answers[:, 0].tolist() == [True, False] and not answers[:, 1].any()


def test_the_question_file_asks_every_level_and_the_hsmm_leaves_out_the_dv_field(tmp_path):
    questions, dv = usable_questions(QUESTIONS)
    names = {q.name for q in questions}
    for prefix in ("LL-", "L-", "C-", "R-", "RR-"):
        assert f"{prefix}aa" in names
    for level in (
        "Seg_Fw",
        "Syl_Stress",
        "Syl_Pos_in_Word_Fw",
        "Word_Pos_in_Phrase_Bw",
        "Phrase_Num_Words",
        "Phrase_Pos_in_Utt_Fw",
        "Utt_Num_Syls",
        "Utt_Num_Phrases",
    ):
        assert any(n.startswith(level) for n in names), level
    by_name = {q.name: q for q in questions}
    lab = "sil^b-ih+n=b@2_2/A:x^x-x+x=x@x/B:1-3@1-1&1-6/C:1@1-6/D:6-6@1-1/E:6-6-1"
    true = {n for n, q in by_name.items() if q(lab)}
    for name in (
        "Seg_Fw==2",
        "Seg_Bw==2",
        "Syl_Num_Segs==3",
        "Syl_Pos_in_Word_Fw==1",
        "Syl_Pos_in_Phrase_Bw==6",
        "Word_Pos_in_Phrase_Fw==1",
        "Word_Pos_in_Phrase_Bw==6",
        "Phrase_Num_Syls==6",
        "Phrase_Num_Words==6",
        "Phrase_Pos_in_Utt_Fw==1",
        "Utt_Num_Syls==6",
        "Utt_Num_Words==6",
        "Utt_Num_Phrases==1",
        "Syl_Stress==1",
        "Utt_Num_Words<=7",
    ):
        assert name in true, name
    for name in (
        "Seg_Fw==1",
        "Syl_Pos_in_Phrase_Fw==6",
        "Word_Pos_in_Phrase_Fw==6",
        "Utt_Num_Phrases==6",
        "Syl_Stress==0",
        "Utt_Num_Words<=5",
    ):
        assert name not in true, name
    hed = tmp_path / "dv.hed"
    hed.write_text('QS "C-aa" {*-aa+*}\nQS "DC-dv3" {*/A:*-dv3+*}\nQS "Seg_Bw==1" {*_1/A:*}\n')
    questions, dv = usable_questions(hed)
    assert [q.name for q in questions] == ["C-aa", "Seg_Bw==1"] and [q.name for q in dv] == ["DC-dv3"]


def test_training_stops_with_a_clear_error_when_too_few_utterances_get_through(tmp_path, capsys):
    from vsynth.bin.hsmm import main

    d = _write_labels(tmp_path, ["0 100000 not a label"])
    (d / ".done").touch()
    data = tmp_path / "data"
    data.mkdir()
    (data / "feats.scp").write_text("")
    (data / "feat_dim").write_text("10\n")
    (data / "frame_rate").write_text("100\n")
    assert main(["train", "--config", str(ROOT / "conf/hsmm.yaml"), str(d), str(data), str(tmp_path / "exp")]) == 1
    err = capsys.readouterr().err
    assert "skipped:" in err and str(d / "lab/s1-bad.lab") in err and "only 0 of 1 utterances usable" in err
    assert not (tmp_path / "exp/model.npz").exists()
    assert main(["synth", str(tmp_path / "exp"), str(d), str(tmp_path / "out")]) == 1
    assert "no HSMM (hsmm train writes it)" in capsys.readouterr().err

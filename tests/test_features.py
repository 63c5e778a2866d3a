"""Stage 7: compact frame features, their dense expansion, outputs with deltas, length checks."""

import random

import numpy as np
import pytest
import yaml
from conftest import ROOT
from test_labels import _three_words

from vsynth.data.ctm import Segment
from vsynth.features.dump import StreamLengthError, check_lengths
from vsynth.features.frames import (
    NUM_INDEX,
    NUMERIC_GROUPS,
    ONE_HOT_GROUPS,
    active_indices,
    compact_features,
    dimension,
    expand,
    thirds,
    window_frames,
)
from vsynth.features.outputs import with_deltas
from vsynth.labels.classes import ACOUSTIC_CLASSES, VISUAL_CLASSES
from vsynth.labels.context import StressLexicon, build_structure, dv_labels, full_context_labels, parse_labels
from vsynth.phones import PHONE_TO_ID, PHONES
from vsynth.synthetic.text import Lexicon, assign_durations, make_sentences

NUM_DVS = 7
NUM_PHONES = len(PHONES)
WINDOW = 16  # frames each side at 100 fps: the seed's K = 33
ALL = [g for g in ONE_HOT_GROUPS] + ["ph_acoustic", "ph_visual"] + list(NUMERIC_GROUPS)


def _random_utterances(n=3, seed=0):
    utts = make_sentences(n, seed=seed, lexicon=Lexicon())
    rng = random.Random(seed)
    out = []
    lexicon = StressLexicon()
    for u in utts:
        assign_durations(u, rng)
        st = build_structure(u.utt, u.phones, u.word_segments, u.text.split(), lexicon)
        frames = int(round(u.phones[-1].end * 100))
        cuts = sorted(rng.sample(range(3, frames - 3), frames // 12))
        bounds = [0] + cuts + [frames]
        dvs = [Segment(a / 100, b / 100, f"dv{rng.randrange(NUM_DVS) + 1:03d}") for a, b in zip(bounds, bounds[1:])]
        st.dvs = dvs
        out.append((st, dvs, frames))
    return out


def _direct(st, dvs, frames, groups):
    """A naive, frame-by-frame construction of the dense vector, written independently of frames.py."""
    phones = st.phones

    def seg_at(segs, t):
        c = (t + 0.5) / 100
        for i, s in enumerate(segs):
            if c < s.end:
                return i
        return len(segs) - 1

    def run(segs, t):
        i = seg_at(segs, t)
        ts = [u for u in range(frames) if seg_at(segs, u) == i]
        return ts.index(t), len(ts)

    rows = []
    for t in range(frames):
        pi, di = seg_at(phones, t), seg_at(dvs, t)
        parts = []
        for g in groups:
            if g == "ph_centre":
                v = np.zeros(41)
                v[PHONE_TO_ID[phones[pi].symbol]] = 1
                parts.append(v)
            elif g == "ph_window":
                for o in range(-WINDOW, WINDOW + 1):
                    v = np.zeros(41)
                    u = t + o
                    v[PHONE_TO_ID[phones[seg_at(phones, u)].symbol] if 0 <= u < frames else PHONE_TO_ID["sil"]] = 1
                    parts.append(v)
            elif g == "ph_context":
                for o in range(-2, 3):
                    v = np.zeros(41)
                    j = pi + o
                    v[PHONE_TO_ID[phones[j].symbol] if 0 <= j < len(phones) else PHONE_TO_ID["sil"]] = 1
                    parts.append(v)
            elif g == "dv_centre":
                v = np.zeros(NUM_DVS + 1)
                v[int(dvs[di].symbol[2:])] = 1
                parts.append(v)
            elif g == "dv_window":
                for o in range(-WINDOW, WINDOW + 1):
                    v = np.zeros(NUM_DVS + 1)
                    u = t + o
                    v[int(dvs[seg_at(dvs, u)].symbol[2:]) if 0 <= u < frames else 0] = 1
                    parts.append(v)
            elif g == "dv_context":
                for o in range(-2, 3):
                    v = np.zeros(NUM_DVS + 1)
                    j = di + o
                    v[int(dvs[j].symbol[2:]) if 0 <= j < len(dvs) else 0] = 1
                    parts.append(v)
            elif g == "ph_acoustic":
                parts.append(np.array([phones[pi].symbol in m for m in ACOUSTIC_CLASSES.values()], float))
            elif g == "ph_visual":
                parts.append(np.array([phones[pi].symbol in m for m in VISUAL_CLASSES.values()], float))
            elif g in ("ph_position", "ph_number", "ph_span", "dv_position", "dv_number", "dv_span"):
                segs = phones if g.startswith("ph") else dvs
                k, n = run(segs, t)
                if g.endswith("position"):
                    third = min(int(3 * (k + 0.5) / n), 2)  # the third of the unit the frame's centre is in
                    parts.append(np.array([third == 0, third == 1, third == 2], float))
                elif g.endswith("number"):
                    parts.append(np.array([n], float))
                else:
                    parts.append(np.array([n - k], float))
            elif g == "dv_phones":
                d = dvs[di]
                parts.append(np.array([sum(p.end > d.start + 1e-9 and p.start < d.end - 1e-9 for p in phones)], float))
            else:
                parts.append(None)  # syllable and higher levels: compared through the numerics below
        rows.append(parts)
    return rows


def test_a_window_in_ms_is_the_seeds_k33_at_100_fps_and_the_same_span_at_other_rates():
    """A shipped system's 160 ms window gives at 100 fps exactly the features of the fixed K = 33
    window of before; at 50 fps it is 17 frames (the same 160 ms each side), at 25 fps 9."""
    from vsynth.dnn.systems import read_system

    system = read_system(ROOT / "conf/features/PHDV.yaml")
    assert [2 * system.window(r) + 1 for r in (100.0, 50.0, 25.0, 200.0)] == [33, 17, 9, 65]
    for st, dvs, frames in _random_utterances(2, seed=4):
        c = compact_features(st, frames, {f"dv{k + 1:03d}": k for k in range(NUM_DVS)}, 100.0)
        before = expand(c, system.groups, NUM_DVS, WINDOW)  # K = 33
        assert np.array_equal(expand(c, system.groups, NUM_DVS, system.window(100.0)), before)
        narrow = expand(c, system.groups, NUM_DVS, system.window(50.0))
        assert narrow.shape[1] == before.shape[1] - 16 * (NUM_PHONES + NUM_DVS + 1)  # 16 positions fewer
    with pytest.raises(ValueError, match="window"):
        window_frames(-1.0, 100.0)


def test_a_bad_window_in_a_feature_system_is_named(tmp_path):
    from vsynth.dnn.systems import read_system
    from vsynth.utils.config import ConfigError

    for bad in ("-5", "wide", "true"):
        f = tmp_path / "S.yaml"
        f.write_text(f"groups: [ph_window]\nwindow_ms: {bad}\n")
        with pytest.raises(ConfigError, match=f"{f}: setting 'window_ms' must be a number of ms >= 0"):
            read_system(f)
    f.write_text("groups: [ph_window]\n")  # none given: the seed's 160 ms
    assert read_system(f).window_ms == 160.0


def test_compact_form_expands_to_the_direct_dense_vector():
    for st, dvs, frames in _random_utterances():
        dv_index = {f"dv{k + 1:03d}": k for k in range(NUM_DVS)}
        c = compact_features(st, frames, dv_index, 100.0)
        groups = [g for g in ALL if g not in ("syl_ph", "syl_dv", "word", "phrase", "utterance")]
        dense = expand(c, groups, NUM_DVS, WINDOW)
        assert dense.shape == (frames, dimension(groups, NUM_DVS, WINDOW))
        direct = np.array([np.concatenate(r) for r in _direct(st, dvs, frames, groups)])
        assert np.array_equal(dense, direct)
        # The sparse form names exactly the ones of the one-hot part.
        act, dense_part, pos = active_indices(c, groups, NUM_DVS, WINDOW)
        rebuilt = np.zeros_like(dense)
        np.put_along_axis(rebuilt, act, 1.0, axis=1)
        rebuilt[:, pos] = dense_part
        assert np.array_equal(rebuilt, dense)


def test_position_flags_are_the_thirds_of_the_unit():
    def flags(n):
        return ["sme"[int(np.argmax(f))] for f in zip(*thirds(np.arange(n), n))]

    assert flags(9) == list("sssmmmeee")  # 3/3/3
    assert flags(1) == ["m"]  # a one-frame unit is its own middle
    assert flags(2) == ["s", "e"]  # a two-frame unit starts and ends
    assert flags(4) == list("smme") and flags(6) == list("ssmmee")
    for n in range(1, 40):  # exactly one flag per frame, and the thirds are as even as they can be
        start, middle, end = thirds(np.arange(n), n)
        assert np.all(start.astype(int) + middle + end == 1)
        assert abs(int(start.sum()) - int(end.sum())) == 0 and abs(int(middle.sum()) - n / 3) <= 1


def test_higher_levels_on_a_three_word_utterance():
    phones, words, dvs = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), dvs=dvs)
    c = compact_features(st, 140, {f"dv{k:03d}": k - 1 for k in range(1, 5)}, 100.0)
    n = c.numerics
    # 'ih' of 'bin' (frames 36-43): first and last frames flag the phone's start and end.
    assert n[36, NUM_INDEX["ph_start"]] == 1 and n[36, NUM_INDEX["ph_end"]] == 0
    assert n[43, NUM_INDEX["ph_end"]] == 1 and n[43, NUM_INDEX["ph_start"]] == 0
    assert n[40, NUM_INDEX["ph_middle"]] == 1 and n[40, NUM_INDEX["ph_frames"]] == 8
    assert n[36, NUM_INDEX["ph_span"]] == 8 and n[43, NUM_INDEX["ph_span"]] == 1
    assert n[36, NUM_INDEX["syl_middle"]] == 1 and n[36, NUM_INDEX["syl_phones"]] == 3
    assert n[30, NUM_INDEX["syl_start"]] == 1 and n[45, NUM_INDEX["syl_end"]] == 1
    assert n[36, NUM_INDEX["phrase_words"]] == 2 and n[100, NUM_INDEX["phrase_words"]] == 1
    assert n[100, NUM_INDEX["utt_phrase_pos"]] == 1.0 and n[36, NUM_INDEX["utt_phrase_pos"]] == 0.5
    assert n[100, NUM_INDEX["utt_word_pos"]] == 1.0 and n[55, NUM_INDEX["utt_word_pos"]] == pytest.approx(2 / 3)
    assert (n[:30, NUM_INDEX["syl_phones"]] == 0).all()  # silence has no syllable
    assert c.ids[36, 0] == PHONE_TO_ID["ih"] and list(c.ids[36, 1:6]) == [
        PHONE_TO_ID[p] for p in ("sil", "b", "ih", "n", "b")
    ]


def test_system_dimensions_match_the_seed():
    dims = {}
    for name in ("A", "B", "C", "D", "E", "DV", "PHDV"):
        groups = yaml.safe_load((ROOT / "conf/features" / f"{name}.yaml").read_text())["groups"]
        dims[name] = dimension(groups, 160, WINDOW)
    higher = 4 + 2 + 4 + 3  # syllable, word, phrase and utterance numerics
    assert dims["D"] == 33 * 41 + 41 * 5 + 57 + 3 + 1 + 1 + higher
    assert dims["A"] == 41 + 57 + 41 * 5 + higher
    assert dims["E"] == dims["D"] - 57 and dims["B"] == dims["A"] + 4 and dims["C"] == dims["A"] - 41 + 33 * 41 + 1
    assert dims["DV"] == 33 * 161 + 161 * 5 + 3 + 1 + 1 + 1 + 4 + 2 + 4 + 3
    assert dims["PHDV"] == dims["D"] + dims["DV"] - (2 + 4 + 3)
    with pytest.raises(ValueError, match="unknown feature group 'ph_magic'"):
        dimension(["ph_magic"], 160, WINDOW)


def test_deltas_by_hand():
    x = np.array([[0.0], [1.0], [4.0], [9.0]])
    y = with_deltas(x)
    assert y.shape == (4, 3)
    assert np.allclose(y[:, 0], [0, 1, 4, 9])
    assert np.allclose(y[:, 1], [0.5, 2.0, 4.0, 2.5])
    assert np.allclose(y[:, 2], [1.0, 2.0, 2.0, -5.0])


def test_stream_length_check():
    assert check_lengths("s1-a", 300, 298, 5) == 2
    with pytest.raises(StreamLengthError, match="utterance s1-b: labels cover 300 frames but the AAM stream has 290"):
        check_lengths("s1-b", 300, 290, 5)
    assert len(PHONES) == 41


def test_features_from_parsed_labels_equal_those_of_the_structure():
    dv_index = {f"dv{k + 1:03d}": k for k in range(NUM_DVS)}
    for st, _, frames in _random_utterances(seed=3):
        back = parse_labels(st.utt, full_context_labels(st), dv_labels(st))
        a, b = compact_features(st, frames, dv_index, 100.0), compact_features(back, frames, dv_index, 100.0)
        assert np.array_equal(a.ids, b.ids) and np.array_equal(a.numerics, b.numerics)


def test_stage_6_reads_the_labels_so_an_edited_label_file_changes_the_inputs(tmp_path):
    import kaldiio

    from vsynth.features.dump import dump_set
    from vsynth.utils.kaldi_io import write_ark

    phones, words, dvs = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), dvs=dvs)
    data, labels = tmp_path / "data", tmp_path / "labels"
    data.mkdir()
    (labels / "lab").mkdir(parents=True)
    write_ark(data / "feats", [("s1-x", np.random.default_rng(0).normal(size=(140, 4)).astype(np.float32))])
    (data / "frame_rate").write_text("100\n")
    (data / "feat_dim").write_text("4\n")
    lab, dv_lab = labels / "lab/s1-x.lab", labels / "lab/s1-x.dv.lab"
    lab.write_text("\n".join(full_context_labels(st)) + "\n")
    dv_lab.write_text("\n".join(dv_labels(st)) + "\n")
    (labels / "labels.scp").write_text(f"s1-x {lab}\n")
    (labels / "dv_labels.scp").write_text(f"s1-x {dv_lab}\n")
    names = [f"dv{k:03d}" for k in range(1, 5)]
    dump_set(labels, data, names, tmp_path / "before", rate=100.0)
    # The user renames the second DV everywhere it stands (both tiers stay consistent).
    for f in (lab, dv_lab):
        f.write_text(f.read_text().replace("dv002", "dv004"))
    dump_set(labels, data, names, tmp_path / "after", rate=100.0)
    before = kaldiio.load_scp(str(tmp_path / "before/ids.scp"))["s1-x"]
    after = kaldiio.load_scp(str(tmp_path / "after/ids.scp"))["s1-x"]
    in_dv2 = slice(33, 58)
    assert (before[in_dv2, 6] == 2).all() and (after[in_dv2, 6] == 4).all()
    assert np.array_equal(before[:, :6], after[:, :6])  # the phone columns are untouched
    # A label file that no longer agrees with itself is named, and the utterance skipped.
    lab.write_text(lab.read_text().replace("/E:3-3-2", "/E:9-3-2", 1))
    counts = dump_set(labels, data, names, tmp_path / "broken", rate=100.0)
    assert counts["skipped"] == 1
    assert f"{lab}:1: utterance s1-x" in (tmp_path / "broken/bad").read_text()


def test_syllable_word_phrase_and_utterance_numerics_match_a_direct_count():
    """Every frame's syllable, word, phrase and utterance numerics, counted directly from the
    structure (independently of frames.py), on random utterances with random DVs."""
    dv_index = {f"dv{k + 1:03d}": k for k in range(NUM_DVS)}
    for st, dvs, frames in _random_utterances(n=4, seed=7):
        c = compact_features(st, frames, dv_index, 100.0)
        syllables = [(w, s) for w, word in enumerate(st.words) for s in range(len(word.syllables))]
        for t in range(frames):
            centre = (t + 0.5) / 100
            pi = next((i for i, p in enumerate(st.phones) if centre < p.end), len(st.phones) - 1)
            di = next((i for i, d in enumerate(dvs) if centre < d.end), len(dvs) - 1)
            want = dict.fromkeys(NUM_INDEX, 0.0)
            loc = st.phone_syllable[pi]
            if loc is not None:
                w, s = loc
                word, syl = st.words[w], st.words[w].syllables[s]
                j, n = syl.phones.index(pi), len(syl.phones)
                third = min(int(3 * (j + 0.5) / n), 2)  # the third of the syllable the phone's centre is in
                want.update(syl_start=third == 0, syl_middle=third == 1, syl_end=third == 2, syl_phones=n)
                lo, hi = st.phones[syl.phones[0]].start, st.phones[syl.phones[-1]].end
                in_syl = [k for k, d in enumerate(dvs) if d.end > lo + 1e-9 and d.start < hi - 1e-9]
                want["syl_dvs"] = len(in_syl)
                if di in in_syl:
                    k = in_syl.index(di)
                    third = min(int(3 * (k + 0.5) / len(in_syl)), 2)
                    want.update(syl_dv_start=third == 0, syl_dv_middle=third == 1, syl_dv_end=third == 2)
                in_phrase = [x for x in syllables if st.words[x[0]].phrase == word.phrase]
                words_in_phrase = sorted({x[0] for x in in_phrase})
                want.update(word_syl_rel=(s + 1) / len(word.syllables), word_syls=len(word.syllables))
                want.update(phrase_syl_rel=(in_phrase.index((w, s)) + 1) / len(in_phrase), phrase_syls=len(in_phrase))
                want.update(phrase_word_rel=(words_in_phrase.index(w) + 1) / len(words_in_phrase))
                want["phrase_words"] = len(words_in_phrase)
                want["utt_syl_pos"] = (syllables.index((w, s)) + 1) / len(syllables)
                want["utt_word_pos"] = (w + 1) / len(st.words)
                want["utt_phrase_pos"] = (word.phrase + 1) / st.num_phrases
            for name in NUM_INDEX:
                if name.startswith(("syl_", "word_", "phrase_", "utt_")):
                    assert c.numerics[t, NUM_INDEX[name]] == pytest.approx(float(want[name])), (st.utt, t, name)


def test_frames_past_the_labels_end_take_the_last_segments():
    """Stage 7 pads an AAM stream up to the tolerance past the labels' end: those frames belong to
    the last phone and the last DV."""
    dv_index = {f"dv{k + 1:03d}": k for k in range(NUM_DVS)}
    st, _, frames = _random_utterances(n=1, seed=9)[0]
    exact, padded = compact_features(st, frames, dv_index, 100.0), compact_features(st, frames + 3, dv_index, 100.0)
    assert np.array_equal(padded.ids[:frames], exact.ids)
    assert (padded.ids[frames:] == exact.ids[-1]).all()


def test_positions_from_both_edges_are_capped_and_inputs_clipped_to_the_training_range():
    """vsynth.features.generalise: the one implementation the duration model, the AAM networks and
    the DV predictor share. For the duration model word 10 of 20 reads as GRID's medial words do
    (2, 2), the first and last words keep their edges; for the networks it is at 0.5, as GRID's
    third word of six; a count past the training range reads as its end and is counted, one
    constant in training is clipped but not counted."""
    from vsynth.features.generalise import EDGE_CAP, InputRange, cap_position, clip_warning, relative_position

    assert EDGE_CAP == 2
    fwd, bwd = cap_position(np.arange(1, 21)), cap_position(np.arange(20, 0, -1))  # words of a 20-word phrase
    assert list(zip(fwd[[0, 1, 9, 18, 19]], bwd[[0, 1, 9, 18, 19]])) == [(1, 2), (2, 2), (2, 2), (2, 2), (2, 1)]
    assert (cap_position(3), cap_position(4)) == (2, 2)  # GRID's third word of six from its start, and from its end
    assert relative_position(10, 20) == 0.5 == relative_position(3, 6) and relative_position(20, 20) == 1.0
    r = InputRange.fit(np.array([[1.0, 6.0], [5.0, 6.0], [3.0, 6.0]]))
    inside, outside = r.clip(np.array([[0.0, 6.0], [4.0, 9.0], [7.0, 6.0]]))
    assert inside.tolist() == [[1.0, 6.0], [4.0, 6.0], [5.0, 6.0]] and outside.tolist() == [True, False, True]
    assert r.outside(np.array([[0.0, 9.0], [7.0, 6.0]]), ["words", "utt_words"]) == "words 7 > 5, words 0 < 1"
    with pytest.raises(ValueError, match="3 columns, a range of 2"):
        r.clip(np.zeros((1, 3)))
    assert clip_warning("dnn_synth", "u1", 30, 120, "frames", "phrase_syls 10 > 5") == (
        "dnn_synth: WARNING: u1: 30 of 120 frames (25%) have inputs outside the training range (phrase_syls 10 > 5), "
        "clipped to it"
    )


def test_a_long_sentences_positions_stay_inside_what_training_saw_in_the_frame_inputs():
    """A 20-word phrase: a word's position is relative, in (0, 1] (word 10 at 0.5, where GRID's
    third word of six is), so it never leaves the range of GRID's phrases; counts stay counts
    (clipped later, to the training range, where the networks read them)."""
    from vsynth.labels.context import StressLexicon, build_structure

    words = ["the", "cat"] * 10
    pron = {"the": ["dh", "ah"], "cat": ["k", "ae", "t"]}
    phones, wsegs, t = [Segment(0.0, 0.1, "sil")], [], 0.1
    for w in words:
        start = t
        for p in pron[w]:
            phones.append(Segment(round(t, 2), round(t + 0.1, 2), p))
            t += 0.1
        wsegs.append(Segment(round(start, 2), round(t, 2), w))
    phones.append(Segment(round(t, 2), round(t + 0.1, 2), "sil"))
    st = build_structure("u", phones, wsegs, words, StressLexicon())
    c = compact_features(st, int(round((t + 0.1) * 100)), {}, 100.0)
    n = c.numerics
    for f in (15, 500, len(n) - 15):  # inside the first word, word 10, the last word
        k = [i for i, w in enumerate(st.words) if phones[st.words[i].phones[0]].start <= f / 100 + 0.005 <
             phones[st.words[i].phones[-1]].end][0]
        assert n[f, NUM_INDEX["phrase_word_rel"]] == pytest.approx((k + 1) / 20), (f, k)
        assert n[f, NUM_INDEX["phrase_words"]] == 20 and 0 < n[f, NUM_INDEX["phrase_syl_rel"]] <= 1
    assert {round(float(v), 3) for v in n[:, NUM_INDEX["word_syl_rel"]]} == {0.0, 1.0}  # silence; monosyllables

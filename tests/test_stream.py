"""Streaming synthesis (issue 43): inputs bounded by a look-ahead, the sliding-window MLPG."""

import random

import numpy as np
import pytest

from vsynth.features.frames import (
    AHEAD_NAMES,
    NUM_INDEX,
    NUMERIC_NAMES,
    Compact,
    active_indices,
    bound_lookahead,
    compact_features,
)
from vsynth.features.outputs import with_deltas
from vsynth.labels.context import NON_SPEECH, StressLexicon, build_structure
from vsynth.mlpg import StreamingMLPG, mlpg
from vsynth.synthetic.text import Lexicon, assign_durations, make_sentences

RATE = 100.0
GROUPS = ["ph_window", "ph_position", "ph_number", "ph_span", "ph_acoustic", "ph_context", "syl_ph", "word",
          "phrase", "utterance"]  # system D's
KEEP = [i for i, n in enumerate(NUMERIC_NAMES) if n not in AHEAD_NAMES]


def _utterances(n, seed):
    rng = random.Random(seed)
    out = []
    for u in make_sentences(n, seed=seed, lexicon=Lexicon(), pause_probability=0.5):
        assign_durations(u, rng)
        out.append(u)
    return out


def _units(phones, lexicon_words):
    """(first phone, last phone + 1, words) of each arrival unit: a word with its phones, or a pause."""
    words = [w for w in lexicon_words if w.symbol not in NON_SPEECH]
    units, i, k = [], 0, 0
    while i < len(phones):
        if phones[i].symbol in NON_SPEECH:
            units.append((i, i + 1, k))
            i += 1
            continue
        w = words[k]
        j = i
        while j < len(phones) and phones[j].symbol not in NON_SPEECH and phones[j].start < w.end - 1e-9:
            j += 1
        k += 1
        units.append((i, j, k))
        i = j
    return units


def _inputs(st, frames, ahead, final):
    c = compact_features(st, frames, {}, RATE, final=final)
    ids, nums, known = bound_lookahead(c.ids, c.numerics, ahead, 16)
    act, dense, _ = active_indices(Compact(ids, nums, known), GROUPS, 0, 16)
    return ids, nums[:, KEEP], act, dense


@pytest.mark.parametrize("ahead", [0, 4, 12, 40])
def test_a_frames_inputs_are_fixed_by_the_units_up_to_its_lookahead(ahead):
    """For every prefix of arrival units, the bounded inputs of each frame that the prefix makes ready
    (before the last unit's first frame by more than the look-ahead) equal those the whole utterance
    gives it: a stream's inputs are the offline system's, frame for frame."""
    lexicon = StressLexicon()
    checked = 0
    for u in _utterances(6, seed=3):
        words = u.word_segments
        text = u.text.split()
        st = build_structure(u.utt, u.phones, words, text, lexicon)
        frames = int(round(u.phones[-1].end * RATE))
        full = _inputs(st, frames, ahead, True)
        spoken = [w for w in words if w.symbol not in NON_SPEECH]
        for a, b, k in _units(u.phones, words):
            phones = u.phones[:b]
            end = phones[-1].end
            n = int(np.sum((np.arange(frames + 1) + 0.5) / RATE < end))
            pst = build_structure(u.utt, phones, spoken[:k], text[:k], lexicon)
            prefix = _inputs(pst, n, ahead, b == len(u.phones))
            first = int(np.searchsorted((np.arange(frames + 1) + 0.5) / RATE, u.phones[a].start))
            ready = frames if b == len(u.phones) else max(0, first - ahead)
            for x, y in zip(prefix, full):
                assert np.array_equal(x[:ready], y[:ready]), (u.utt, a, b, ready)
            checked += ready
    assert checked > 1000


def test_lookahead_bounds_the_inputs():
    """Without look-ahead a frame sees no later word's phones and no phrase or utterance count until
    they are known; with all the look-ahead there is, the bounded inputs are the offline ones."""
    u = _utterances(1, seed=5)[0]
    st = build_structure(u.utt, u.phones, u.word_segments, u.text.split(), StressLexicon())
    frames = int(round(u.phones[-1].end * RATE))
    c = compact_features(st, frames, {}, RATE)
    ids, nums, known = bound_lookahead(c.ids, c.numerics, 0, 16)
    assert (nums[:-1, NUM_INDEX["utt_word_pos"]] == 0).all()  # the utterance's end is known at its last unit only
    assert (ids != c.ids).any()
    # The unit window: a word begun is known to its end, the next unit not before it starts.
    act0, _, _ = active_indices(Compact(ids, nums, known), ["ph_window"], 0, 16)
    act, _, _ = active_indices(Compact(c.ids, c.numerics), ["ph_window"], 0, 16)
    assert np.array_equal(act0[:, :17], act[:, :17]) and not np.array_equal(act0, act)
    start = nums[:, NUM_INDEX["unit_start"]]
    for t in range(0, frames - 16, 7):
        assert known[t].tolist() == [bool(start[t + k] <= t) for k in range(1, 17)]
    ids, nums, known = bound_lookahead(c.ids, c.numerics, 10**6, 16)
    assert np.array_equal(ids, c.ids) and np.array_equal(nums, c.numerics) and known.all()


def _means(t=240, d=5, seed=0):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(size=(t, d)), 0)
    variances = np.r_[np.ones(d), 0.3 * np.ones(d), 0.2 * np.ones(d)]
    return with_deltas(x) + rng.normal(scale=0.3, size=(t, 3 * d)), variances


def test_streaming_mlpg_pushed_in_pieces_is_the_same_as_run_whole():
    m, v = _means()
    whole = StreamingMLPG(v, 4).run(m)
    s, parts = StreamingMLPG(v, 4), []
    for i in range(0, len(m), 7):
        got = s.push(m[i : i + 7])
        assert len(s.out) == max(0, min(len(m), i + 7) - 4)  # each frame once its 4 frames ahead are in
        parts.append(got)
    parts.append(s.finish())
    assert np.array_equal(np.vstack(parts), whole)


def test_streaming_mlpg_approaches_mlpg_with_lookahead():
    m, v = _means()
    full = mlpg(m, v)
    errors = [np.sqrt(((StreamingMLPG(v, a).run(m) - full) ** 2).mean()) for a in (0, 2, 4, 8, 16)]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-3 * full.std()
    with pytest.raises(ValueError, match="ahead"):
        StreamingMLPG(v, -1)


def test_streaming_mlpg_in_blocks_with_a_held_future():
    """Blocks of 4 frames, each given out once 3 frames past its end are in; the window's future held
    at its last prediction: the same pushed in pieces as run whole, near MLPG over the utterance.
    (That the held future beats a free end is measured on GRID's dev set, docs/live.md: it depends
    on the speaker's trajectories and the network's variances, not on any signal made up here.)"""
    rng = np.random.default_rng(1)
    t, d = 300, 4
    time_s = np.arange(t)[:, None] / 100.0
    x = np.sin(2 * np.pi * rng.uniform(3, 6, d) * time_s + rng.uniform(0, 6, d))
    m = with_deltas(x) + rng.normal(scale=0.3, size=(t, 3 * d)) * np.r_[np.ones(d), 0.1 * np.ones(2 * d)]
    v = np.r_[0.09 * np.ones(d), 0.0009 * np.ones(2 * d)]
    whole = StreamingMLPG(v, 3, block=4, hold=20).run(m)
    s, parts = StreamingMLPG(v, 3, block=4, hold=20), []
    for i in range(0, t, 5):
        parts.append(s.push(m[i : i + 5]))
        assert s.emitted % 4 == 0 and s.emitted <= min(t, i + 5) - 3
    parts.append(s.finish())
    assert np.array_equal(np.vstack(parts), whole) and len(whole) == t
    full = mlpg(m, v)
    assert np.sqrt(((whole - full) ** 2).mean()) < 0.2 * x.std()
    with pytest.raises(ValueError, match="block >= 1"):
        StreamingMLPG(v, 3, block=0)

"""Frame-level input features (Table 1 of Thangthai et al., 2016) in a compact form, and their dense expansion.

Compact form of an utterance at the modelling frame rate (T frames; 100 fps by default):
- ``ids`` (T, 12) int: phone id of the frame, its phone context (LL L C R RR, ids of the phone
  segments around), and the same for DVs (DV ids offset by 1; 0 is padding);
- ``numerics`` (T, len(NUMERIC_NAMES)) float: positions, counts and spans (names below); a position
  in a word, a phrase or the utterance is relative, position / count in (0, 1]
  (:func:`vsynth.features.generalise.relative_position`), so that a sentence longer than any in
  training has positions inside the range training saw (its counts are clipped to it where the
  networks read them).
The window of unit identities (K = 2 * window + 1 frames: ``window`` frames before and after,
padded with sil / no DV; the seed's K = 33 at 100 fps, 160 ms each side, :data:`WINDOW_MS`) and the
57 acoustic classes of the current phone are derived from ``ids`` at expansion, so nothing sparse
is ever stored. :func:`expand` builds the exact dense vector of a system, :func:`dimension` says
its size, and :func:`active_indices` lists the non-zero one-hot positions (for a sparse first
layer that gathers weight rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsynth.data.ctm import Segment
from vsynth.features.generalise import relative_position
from vsynth.labels.classes import ACOUSTIC_CLASSES, VISUAL_CLASSES
from vsynth.labels.context import Structure
from vsynth.phones import PHONE_TO_ID, PHONES, SILENCE

NUM_PHONES = len(PHONES)
WINDOW_MS = 160.0  # the seed's window: K = 33 frames at 100 fps, 160 ms each side of the frame
ID_COLUMNS = ("ph", "ph_ll", "ph_l", "ph_c", "ph_r", "ph_rr", "dv", "dv_ll", "dv_l", "dv_c", "dv_r", "dv_rr")
NUMERIC_NAMES = (
    "ph_start",
    "ph_middle",
    "ph_end",
    "ph_frames",
    "ph_span",
    "dv_start",
    "dv_middle",
    "dv_end",
    "dv_frames",
    "dv_span",
    "dv_phones",
    "syl_start",
    "syl_middle",
    "syl_end",
    "syl_phones",
    "syl_dv_start",
    "syl_dv_middle",
    "syl_dv_end",
    "syl_dvs",
    "word_syl_rel",
    "word_syls",
    "phrase_syl_rel",
    "phrase_syls",
    "phrase_word_rel",
    "phrase_words",
    "utt_syl_pos",
    "utt_word_pos",
    "utt_phrase_pos",
    *("ahead_r", "ahead_rr", "ahead_phrase", "ahead_utt", "unit_start"),
)
# When each frame's inputs become known to a streaming synthesis (frames from the frame to the start
# of the arrival unit that completes them; :func:`bound_lookahead`): no feature group reads them.
AHEAD_NAMES = NUMERIC_NAMES[-5:]
NUM_INDEX = {n: i for i, n in enumerate(NUMERIC_NAMES)}
_SYL_POSITION = [NUM_INDEX[n] for n in ("syl_start", "syl_middle", "syl_end")]
_SYL_DV_POSITION = [NUM_INDEX[n] for n in ("syl_dv_start", "syl_dv_middle", "syl_dv_end")]
ACOUSTIC_TABLE = np.array([[p in members for members in ACOUSTIC_CLASSES.values()] for p in PHONES], np.float32)
VISUAL_TABLE = np.array([[p in members for members in VISUAL_CLASSES.values()] for p in PHONES], np.float32)
CLASS_TABLES = {"ph_acoustic": ACOUSTIC_TABLE, "ph_visual": VISUAL_TABLE}  # binary classes of the current phone

# Feature groups: name -> (kind, width). One-hot groups are sized by their unit count; a width of
# None is the window's, 2 * window + 1.
ONE_HOT_GROUPS = {
    "ph_centre": ("ph", 1),
    "ph_window": ("ph", None),
    "ph_context": ("ph_ctx", 5),
    "dv_centre": ("dv", 1),
    "dv_window": ("dv", None),
    "dv_context": ("dv_ctx", 5),
}
NUMERIC_GROUPS = {
    "ph_position": ["ph_start", "ph_middle", "ph_end"],
    "ph_number": ["ph_frames"],
    "ph_span": ["ph_span"],
    "dv_position": ["dv_start", "dv_middle", "dv_end"],
    "dv_number": ["dv_frames"],
    "dv_span": ["dv_span"],
    "dv_phones": ["dv_phones"],
    "syl_ph": ["syl_start", "syl_middle", "syl_end", "syl_phones"],
    "syl_dv": ["syl_dv_start", "syl_dv_middle", "syl_dv_end", "syl_dvs"],
    "word": ["word_syl_rel", "word_syls"],
    "phrase": ["phrase_syl_rel", "phrase_syls", "phrase_word_rel", "phrase_words"],
    "utterance": ["utt_syl_pos", "utt_word_pos", "utt_phrase_pos"],
}
ALL_GROUPS = tuple(ONE_HOT_GROUPS) + tuple(CLASS_TABLES) + tuple(NUMERIC_GROUPS)
DV_GROUPS = tuple(g for g in ALL_GROUPS if g.startswith(("dv_", "syl_dv")))  # the groups read from the DV tier


def window_frames(window_ms: float, rate: float) -> int:
    """Frames each side of the window that reaches ``window_ms`` from a frame at ``rate`` fps:
    16 for the seed's 160 ms at 100 fps (K = 33), 8 at 50 fps, 4 at 25."""
    if window_ms < 0 or rate <= 0:
        raise ValueError(f"a window of {window_ms} ms at {rate} fps")
    return int(round(window_ms * rate / 1000.0))


def _width(group: str, window: int) -> int:
    width = ONE_HOT_GROUPS[group][1]
    return 2 * window + 1 if width is None else width


def uses_dvs(groups: list[str]) -> bool:
    """Whether a feature system has inputs from the DVs (and so needs oracle or predicted DVs)."""
    return any(g in DV_GROUPS for g in groups)


@dataclass
class Compact:
    ids: np.ndarray  # (T, 12) int32
    numerics: np.ndarray  # (T, N) float32
    known: np.ndarray | None = None  # (T, W) a stream's: which of the window's W frames ahead it knows


def segments_per_frame(segs: list[Segment], num_frames: int, rate: float) -> np.ndarray:
    """Index of the segment covering each frame centre (the last one past the end)."""
    ends = np.array([s.end for s in segs])
    centres = (np.arange(num_frames) + 0.5) / rate
    return np.minimum(np.searchsorted(ends, centres, side="right"), len(segs) - 1)


def thirds(offset, length):
    """The seed's start/middle/end position flags: the third of its unit that an element (a frame in
    its phone or DV, a phone in its syllable) falls in, by the element's centre, (offset + 0.5) /
    length. A unit of 9 frames gets 3/3/3 flags, of 4 frames 1/2/1; a unit of 1 is its middle; a unit
    of 2 is a start and an end. Exactly one flag is set per element. Returns (start, middle, end)."""
    third = np.minimum(np.floor(3 * (np.asarray(offset) + 0.5) / np.asarray(length)), 2)
    return third == 0, third == 1, third == 2


def _position(idx: np.ndarray):
    """Per frame: start/middle/end flags (:func:`thirds`) within runs of equal idx, run length,
    frames to the run end."""
    n = len(idx)
    change = np.r_[True, idx[1:] != idx[:-1]]
    starts = np.nonzero(change)[0]
    lengths = np.diff(np.r_[starts, n])
    run = np.cumsum(change) - 1
    offset = np.arange(n) - starts[run]
    length = lengths[run]
    first, middle, last = thirds(offset, length)
    return first, middle, last, length, length - offset


def compact_features(st: Structure, num_frames: int, dv_index: dict[str, int], rate: float,
                     final: bool = True) -> Compact:
    """The compact inputs of an utterance's labels (its :class:`Structure`, DV tier included);
    ``final=False``: the structure is the start of an utterance whose next units are still to come
    (a stream's): what its end would make known is not known yet (:func:`_ahead`)."""
    phones, dvs = st.phones, st.dvs
    ph_ids = np.array([PHONE_TO_ID[p.symbol] for p in phones])
    pf = segments_per_frame(phones, num_frames, rate)
    ids = np.zeros((num_frames, len(ID_COLUMNS)), np.int32)
    sil = PHONE_TO_ID[SILENCE]

    def ctx(seq: np.ndarray, idx: np.ndarray, pad: int) -> np.ndarray:
        """Per frame, the units at offsets -2..2 of the frame's unit (``pad`` past either end)."""
        padded = np.r_[[pad, pad], seq, [pad, pad]]
        return padded[idx[:, None] + np.arange(5)]

    ids[:, 0] = ph_ids[pf]
    ids[:, 1:6] = ctx(ph_ids, pf, sil)
    num = np.zeros((num_frames, len(NUMERIC_NAMES)), np.float32)
    first, middle, last, length, span = _position(pf)
    num[:, NUM_INDEX["ph_start"]], num[:, NUM_INDEX["ph_middle"]], num[:, NUM_INDEX["ph_end"]] = first, middle, last
    num[:, NUM_INDEX["ph_frames"]], num[:, NUM_INDEX["ph_span"]] = length, span
    if dvs:
        dv_ids = np.array([dv_index[d.symbol] + 1 for d in dvs])
        df = segments_per_frame(dvs, num_frames, rate)
        ids[:, 6] = dv_ids[df]
        ids[:, 7:12] = ctx(dv_ids, df, 0)
        first, middle, last, length, span = _position(df)
        num[:, NUM_INDEX["dv_start"]], num[:, NUM_INDEX["dv_middle"]], num[:, NUM_INDEX["dv_end"]] = first, middle, last
        num[:, NUM_INDEX["dv_frames"]], num[:, NUM_INDEX["dv_span"]] = length, span
        num[:, NUM_INDEX["dv_phones"]] = np.array([len(st.phones_in_dv(k)) for k in range(len(dvs))])[df]
    # Syllable and higher levels, per phone, then spread to frames.
    per_phone = np.zeros((len(phones), len(NUMERIC_NAMES)), np.float32)
    syl_count = st.num_syllables
    syl_index = {}
    k = 0
    for w, word in enumerate(st.words):
        for s in range(len(word.syllables)):
            syl_index[(w, s)] = k
            k += 1
    in_phrase: dict[int, tuple[list, list]] = {}
    for i, loc in enumerate(st.phone_syllable):
        if loc is None:
            continue
        w, s = loc
        word = st.words[w]
        syl = word.syllables[s]
        j = syl.phones.index(i)
        row = per_phone[i]
        row[_SYL_POSITION] = thirds(j, len(syl.phones))
        row[NUM_INDEX["syl_phones"]] = len(syl.phones)
        if dvs:
            row[NUM_INDEX["syl_dvs"]] = len(st.dvs_in_syllable(w, s))
        if word.phrase not in in_phrase:  # once per phrase
            in_phrase[word.phrase] = (st.syllables_in_phrase(word.phrase), st.words_in_phrase(word.phrase))
        sylls, words = in_phrase[word.phrase]
        row[NUM_INDEX["word_syl_rel"]] = relative_position(s + 1, len(word.syllables))
        row[NUM_INDEX["phrase_syl_rel"]] = relative_position(sylls.index((w, s)) + 1, len(sylls))
        row[NUM_INDEX["phrase_word_rel"]] = relative_position(words.index(w) + 1, len(words))
        row[NUM_INDEX["word_syls"]] = len(word.syllables)
        row[NUM_INDEX["phrase_syls"]] = len(sylls)
        row[NUM_INDEX["phrase_words"]] = len(words)
        row[NUM_INDEX["utt_syl_pos"]] = (syl_index[(w, s)] + 1) / syl_count
        row[NUM_INDEX["utt_word_pos"]] = (w + 1) / len(st.words)
        row[NUM_INDEX["utt_phrase_pos"]] = (word.phrase + 1) / st.num_phrases
    levels = [NUM_INDEX[n] for n in NUMERIC_NAMES if not n.startswith(("ph_", "dv_", "syl_dv_"))]
    num[:, levels] = per_phone[pf][:, levels]
    if dvs:
        # Position of the frame's DV among the DVs of its syllable.
        # It depends on the frame's (phone, DV) pair only: computed once per pair.
        df = segments_per_frame(dvs, num_frames, rate)
        pairs, frame_pair = np.unique(np.stack([pf, df], 1), axis=0, return_inverse=True)
        per_pair = np.zeros((len(pairs), len(_SYL_DV_POSITION)), np.float32)
        for k, (ph, dv) in enumerate(pairs):
            loc = st.phone_syllable[ph]
            if loc is None:
                continue
            in_syl = st.dvs_in_syllable(*loc)
            if dv in in_syl:
                per_pair[k] = thirds(in_syl.index(dv), len(in_syl))
        covered = per_pair.any(1)[frame_pair.ravel()]
        num[np.ix_(covered, _SYL_DV_POSITION)] = per_pair[frame_pair.ravel()[covered]]
    num[:, [NUM_INDEX[n] for n in AHEAD_NAMES]] = _ahead(st, pf, num_frames, rate, final)
    return Compact(ids, num)


UNKNOWN = 1e9  # frames until what an utterance still to come makes known: never, as far as anyone knows


def _ahead(st: Structure, pf: np.ndarray, num_frames: int, rate: float, final: bool = True) -> np.ndarray:
    """(T, 5): for each frame t, the frames from t to the start of the arrival unit that makes its
    next phone (R), the one after (RR), its phrase's extent and the utterance's extent known; and
    the frame at which its own unit starts (a frame number, not a distance).

    A streaming synthesis is given its input as *arrival units*, in time order, each whole with its
    timings when it starts: a word with its phones, or a phone outside words (a pause). A unit
    "starts" at the first frame whose centre its first phone covers (the frames of
    :func:`segments_per_frame`). R is known once R's unit has started; the phrase's word and
    syllable counts once the first word of the next phrase has (the last phrase: once the
    utterance's last unit has); the utterance's counts once its last unit has. Frames of the current
    phone's own unit are known when the frame is (a unit is whole from its start). Where the
    structure is not ``final`` its last unit is not known to be the utterance's: the last phrase's
    and the utterance's counts are not known at all (:data:`UNKNOWN`)."""
    phones = st.phones
    n = len(phones)
    starts = np.array([p.start for p in phones])
    centres = (np.arange(num_frames) + 0.5) / rate
    first = np.searchsorted(centres, starts, side="left")  # first frame of each phone (its centre >= its start)
    word_first = {}
    for i, w in enumerate(st.phone_word):
        if w is not None:
            word_first.setdefault(w, i)
    unit_first = np.array([i if w is None else word_first[w] for i, w in enumerate(st.phone_word)])
    unit_start = first[unit_first]  # (phones,) start frame of each phone's arrival unit
    last_unit = unit_start[-1] if final else UNKNOWN
    phrase_known = {}
    for p in range(st.num_phrases):
        nxt = [word_first[w] for w, word in enumerate(st.words) if word.phrase == p + 1]
        phrase_known[p] = first[min(nxt)] if nxt else last_unit
    phrase_at = np.array([0 if ph is None else phrase_known[ph] for ph in st.phone_phrase])
    t = np.arange(num_frames)
    after = lambda k: np.where(pf + k < n, unit_start[np.minimum(pf + k, n - 1)], -1)  # noqa: E731  (padding: known)
    r, rr = after(1), after(2)
    phrase = np.where(np.array([ph is not None for ph in st.phone_phrase])[pf], phrase_at[pf], -1)
    out = np.stack([np.maximum(r - t, 0) * (r >= 0), np.maximum(rr - t, 0) * (rr >= 0),
                    np.maximum(phrase - t, 0) * (phrase >= 0), np.maximum(last_unit - t, 0), unit_start[pf]], 1)
    return out.astype(np.float32)


def bound_lookahead(ids: np.ndarray, numerics: np.ndarray, ahead: int,
                    window: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compact inputs (raw numerics) as a synthesis sees them when frame t is made with the
    arrival units that start by frame t + ``ahead`` (:func:`_ahead`): the next phones not yet known
    are silence (the context's padding), the phrase's and the utterance's counts and positions not
    yet known are 0 (as a silence frame has them). Returns (ids, numerics, known): ``known`` (T,
    ``window``) says which of the unit window's frames t + 1 .. t + ``window`` the units so far
    cover (a unit comes whole: a word begun gives all its phones), the rest padding at expansion
    (:func:`active_indices`). Every value left is one the known units fix, so the inputs of frame t
    are the same whether made from the whole utterance or from its units up to t + ``ahead``
    (tests/test_stream.py)."""
    ids, numerics = ids.copy(), numerics.copy()
    a = numerics[:, [NUM_INDEX[n] for n in AHEAD_NAMES]]
    sil = PHONE_TO_ID[SILENCE]
    ids[a[:, 0] > ahead, ID_COLUMNS.index("ph_r")] = sil
    ids[a[:, 1] > ahead, ID_COLUMNS.index("ph_rr")] = sil
    for k, group in ((2, "phrase"), (3, "utterance")):
        numerics[np.ix_(a[:, k] > ahead, [NUM_INDEX[n] for n in NUMERIC_GROUPS[group]])] = 0.0
    n = len(ids)
    unit_start = a[:, 4]
    t = np.arange(n)[:, None]
    f = t + np.arange(1, window + 1)[None, :]  # the window's frames ahead
    known = (f >= n) | (unit_start[np.minimum(f, n - 1)] <= t + ahead)  # past the end: padding either way
    return ids, numerics, known


def _unit_count(kind: str, num_dvs: int) -> int:
    return NUM_PHONES if kind.startswith("ph") else num_dvs + 1  # DV id 0 is padding


def dimension(groups: list[str], num_dvs: int, window: int) -> int:
    """Size of the dense input vector of a feature-group list (``window``: frames each side)."""
    d = 0
    for g in groups:
        if g in ONE_HOT_GROUPS:
            d += _width(g, window) * _unit_count(ONE_HOT_GROUPS[g][0], num_dvs)
        elif g in CLASS_TABLES:
            d += CLASS_TABLES[g].shape[1]
        elif g in NUMERIC_GROUPS:
            d += len(NUMERIC_GROUPS[g])
        else:
            raise ValueError(f"unknown feature group '{g}' (known: {', '.join(ALL_GROUPS)})")
    return d


def _window_ids(column: np.ndarray, pad: int, window: int, known: np.ndarray | None = None) -> np.ndarray:
    """(T, 2 * window + 1) unit ids at frame offsets -window..+window, padded; the frames ahead
    that ``known`` (T, window) leaves out (a stream's, :func:`bound_lookahead`) are padding too."""
    padded = np.r_[np.full(window, pad), column, np.full(window, pad)]
    idx = np.arange(len(column))[:, None] + np.arange(2 * window + 1)[None, :]
    out = padded[idx]
    if known is not None and window:
        out[:, window + 1 :][~known[:, :window]] = pad
    return out


def _one_hot_ids(c: Compact, group: str, window: int) -> np.ndarray:
    """(T, width) unit ids whose one-hot blocks make up a one-hot group."""
    if group == "ph_centre":
        return c.ids[:, :1]
    if group == "dv_centre":
        return c.ids[:, 6:7]
    if group == "ph_window":
        return _window_ids(c.ids[:, 0], PHONE_TO_ID[SILENCE], window, c.known)
    if group == "dv_window":
        return _window_ids(c.ids[:, 6], 0, window, c.known)
    if group == "ph_context":
        return c.ids[:, 1:6]
    return c.ids[:, 7:12]


def active_indices(
    c: Compact, groups: list[str], num_dvs: int, window: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, n_active) positions of the ones of the one-hot groups in the dense vector, (T, n_dense)
    the dense part (acoustic classes and numerics), and the dense part's positions, laid out as
    :func:`expand` lays them out (a stream's unit windows as ``c.known`` bounds them)."""
    offset = 0
    active, dense_cols, dense_pos = [], [], []
    for g in groups:
        if g in ONE_HOT_GROUPS:
            width, n = _width(g, window), _unit_count(ONE_HOT_GROUPS[g][0], num_dvs)
            active.append(offset + np.arange(width)[None, :] * n + _one_hot_ids(c, g, window))
            offset += width * n
        elif g in CLASS_TABLES:
            table = CLASS_TABLES[g]
            dense_cols.append(table[c.ids[:, 0]])
            dense_pos.append(offset + np.arange(table.shape[1]))
            offset += table.shape[1]
        else:
            cols = [NUM_INDEX[n] for n in NUMERIC_GROUPS[g]]
            dense_cols.append(c.numerics[:, cols])
            dense_pos.append(offset + np.arange(len(cols)))
            offset += len(cols)
    t = len(c.ids)
    act = np.hstack(active) if active else np.zeros((t, 0), np.int64)
    dense = np.hstack(dense_cols) if dense_cols else np.zeros((t, 0), np.float32)
    pos = np.concatenate(dense_pos) if dense_pos else np.zeros(0, np.int64)
    return act.astype(np.int64), dense.astype(np.float32), pos


def expand(c: Compact, groups: list[str], num_dvs: int, window: int) -> np.ndarray:
    """The exact dense input vectors (T, dimension) of a system."""
    act, dense, pos = active_indices(c, groups, num_dvs, window)
    out = np.zeros((len(c.ids), dimension(groups, num_dvs, window)), np.float32)
    np.put_along_axis(out, act, 1.0, axis=1)
    out[:, pos] = dense
    return out

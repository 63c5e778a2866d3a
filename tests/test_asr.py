"""Audio-only lip sync: audio checks, cutting at pauses, joining pieces, pseudo-words, recognition
scoring, and pocketsphinx recognition in each mode (on real GRID clips where the corpus is here)."""

import math
import wave

import numpy as np
import pytest

from vsynth.align.evaluate import edit_alignment, error_rate, phone_boundary_agreement
from vsynth.align.recognise import (
    RecogniseError,
    Recogniser,
    _grammar_body,
    cut_at_pauses,
    join_pieces,
    pseudo_words,
    speech_frames,
    unigram_arpa,
)
from vsynth.corpus.grid import words_from_id
from vsynth.data.ctm import Segment
from vsynth.media import MediaError, read_audio, write_wav
from vsynth.phones import PHONE_TO_ID

RATE = 16000


def bursts(pattern, rate=RATE, seed=0):
    """A 'recording' of voiced bursts and silences: pattern is [(seconds, loud?)...]."""
    rng = np.random.default_rng(seed)
    parts = []
    for seconds, loud in pattern:
        n = int(seconds * rate)
        t = np.arange(n) / rate
        x = 6000 * np.sin(2 * np.pi * 140 * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 3 * t)) if loud else np.zeros(n)
        parts.append(x + rng.normal(0, 20, n))
    return np.concatenate(parts).astype(np.int16)


def test_speech_frames_find_bursts_not_silence_or_steady_noise():
    assert speech_frames(np.zeros(RATE, np.int16)).sum() == 0
    noise = np.random.default_rng(0).normal(0, 2000, RATE).astype(np.int16)
    assert speech_frames(noise).sum() == 0  # a steady noise: nothing above its own level
    x = bursts([(0.5, False), (0.5, True), (0.5, False)])
    s = speech_frames(x)
    assert 40 <= s.sum() <= 60 and not s[:45].any() and s[55:95].all()


def test_cut_at_pauses_cuts_in_the_pauses_and_covers_the_recording():
    pattern = [(0.3, False)] + [(3.0, True), (0.6, False)] * 8  # 28.8 s, a pause every 3.6 s
    x = bursts(pattern)
    pieces = cut_at_pauses(x, max_piece=8.0, min_piece=2.0)
    assert pieces[0][0] == 0 and pieces[-1][1] == len(x)
    assert all(a[1] == b[0] for a, b in zip(pieces, pieces[1:]))  # contiguous
    assert all(b - a <= 8.0 * RATE for a, b in pieces) and len(pieces) >= 4
    speech = speech_frames(x)
    for _, cut in pieces[:-1]:
        assert not speech[cut // 160 - 5 : cut // 160 + 5].any(), cut / RATE  # inside a pause
    assert cut_at_pauses(x[: 5 * RATE], max_piece=8.0) == [(0, 5 * RATE)]
    # No pause at all: cut at the quietest frame, still within the limit.
    loud = bursts([(20.0, True)])
    assert all(b - a <= 8 * RATE for a, b in cut_at_pauses(loud, 8.0))


def test_join_pieces_makes_inner_silences_pauses():
    p1 = [Segment(0, 0.2, "sil"), Segment(0.2, 0.5, "b"), Segment(0.5, 0.7, "ih"), Segment(0.7, 1.0, "sil")]
    p2 = [Segment(0, 0.1, "sil"), Segment(0.1, 0.4, "n"), Segment(0.4, 0.8, "sil")]
    w1, w2 = [Segment(0.2, 0.7, "bi")], [Segment(0.1, 0.4, "n")]
    phones, words = join_pieces([(0.0, p1, w1), (1.0, p2, w2)], end=2.0)
    assert [p.symbol for p in phones] == ["sil", "b", "ih", "sp", "n", "sil"]
    assert phones[3] == Segment(0.7, 1.1, "sp") and phones[-1] == Segment(1.4, 2.0, "sil")
    assert words == [Segment(0.2, 0.7, "bi"), Segment(1.1, 1.4, "n")]


def test_pseudo_words_are_syllables_between_pauses():
    syms = ["sil", "b", "ih", "n", "b", "l", "uw", "sp", "s", "sil"]
    phones = [Segment(i / 10, (i + 1) / 10, s) for i, s in enumerate(syms)]
    words = pseudo_words(phones)
    assert [w.symbol for w in words] == ["b_ih_n", "b_l_uw", "s"]
    assert words[1] == Segment(0.4, 0.7, "b_l_uw")


def test_edit_alignment_error_rate_and_boundaries_by_hand():
    assert edit_alignment(list("abc"), list("abc")) == (0, [(0, 0), (1, 1), (2, 2)])
    d, hits = edit_alignment(list("abcd"), list("axcdd"))
    assert d == 2 and hits[:2] == [(0, 0), (2, 2)] and len(hits) == 3 and hits[2][0] == 3
    er = error_rate({"u": "bin blue at".split(), "v": ["now"]}, {"u": "bin at".split()})
    assert er == {"errors": 2, "reference": 4, "rate": 0.5}
    ref = {"u": [Segment(0, 0.1, "sil"), Segment(0.1, 0.3, "b"), Segment(0.3, 0.5, "ih"), Segment(0.5, 0.6, "n")]}
    hyp = {"u": [Segment(0.12, 0.25, "b"), Segment(0.25, 0.6, "eh"), Segment(0.6, 0.7, "n")]}
    b = phone_boundary_agreement(ref, hyp, 0.04)
    # hits: b (20, 50 ms), n (100, 100 ms)
    assert b["phones"] == 3 and b["matched"] == 2 and b["boundaries"] == 4
    assert b["mean_abs_diff_ms"] == pytest.approx(67.5) and b["within_tolerance"] == pytest.approx(0.25)


def test_grid_grammar_and_word_list_hold_the_corpus_words():
    from conftest import ROOT

    body = _grammar_body((ROOT / "local/grid/grid.jsgf").read_text())
    import re

    words = set(re.findall(r"(?<![<#\w])[a-z][a-z'.]*", body))
    listed = set((ROOT / "local/grid/grid_words.txt").read_text().split())
    assert words == listed and len(words) == 51 and "w" not in words and "sentence" not in words
    arpa = unigram_arpa(["bin", "blue"])
    assert "ngram 1=4" in arpa and "-0.4771 bin" in arpa and arpa.rstrip().endswith("\\end\\")


def test_read_audio_checks_and_resamples(tmp_path):
    t = np.arange(44100 * 2) / 44100
    stereo = (np.stack([np.sin(2 * np.pi * 200 * t), np.sin(2 * np.pi * 300 * t)], 1) * 8000).astype(np.int16)
    f = tmp_path / "stereo44k.wav"
    with wave.open(str(f), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(44100)
        w.writeframes(stereo.tobytes())
    x = read_audio(f)
    assert abs(len(x) - 32000) <= 160 and x.dtype == np.int16 and np.abs(x).max() > 1000
    data = f.read_bytes()
    (tmp_path / "cut.wav").write_bytes(data[: len(data) // 3])
    with pytest.raises(MediaError, match=r"cut\.wav: truncated: its header declares"):
        read_audio(tmp_path / "cut.wav")
    (tmp_path / "notes.wav").write_text("these are my notes, not audio\n" * 40)
    with pytest.raises(MediaError, match=r"notes\.wav: cannot decode audio"):
        read_audio(tmp_path / "notes.wav")
    with pytest.raises(MediaError, match=r"nothing\.wav: file does not exist"):
        read_audio(tmp_path / "nothing.wav")


def test_recogniser_rejects_silence_and_bad_settings(tmp_path):
    rec = Recogniser("allphone")
    with pytest.raises(RecogniseError, match="u1: no speech found"):
        rec.recognise("u1", np.zeros(3 * RATE, np.int16))
    with pytest.raises(RecogniseError, match="unknown recognition mode"):
        Recogniser("dictation")
    with pytest.raises(RecogniseError, match="needs a JSGF grammar or a word list"):
        Recogniser("grammar")
    bad = tmp_path / "bad.jsgf"
    bad.write_text("#JSGF V1.0;\ngrammar g;\npublic <s> = bin | snorblewickity;\n")
    with pytest.raises(RecogniseError, match="bad.jsgf: word 'snorblewickity' is in neither"):
        Recogniser("grammar", grammar=bad)


def test_phone_loop_on_made_up_audio_covers_the_recording():
    """The project's own audio (voiced bursts): the phone loop gives 41-symbol phones that tile it."""
    x = bursts([(0.4, False), (0.8, True), (0.3, False), (0.8, True), (0.4, False)])
    r = Recogniser("allphone").recognise("u", x)
    assert r.path == "allphone" and not r.fallback and r.phones[0].symbol == "sil"
    assert all(p.symbol in PHONE_TO_ID for p in r.phones)
    assert r.phones[0].start == 0 and r.phones[-1].end == pytest.approx(len(x) // 160 / 100)
    assert all(a.end == pytest.approx(b.start) for a, b in zip(r.phones, r.phones[1:]))
    assert math.isnan(r.confidence) and r.words


@pytest.fixture(scope="module")
def grid_audio(grid):
    return {sid: read_audio(grid / "video" / f"{sid}.mp4") for sid in ("bbie8n", "bgaa6n", "lwae8n", "pbio7a")}


def test_grid_clip_in_grammar_mode_gives_its_transcript(grid, grid_audio):
    from conftest import ROOT

    rec = Recogniser("grammar", grammar=ROOT / "local/grid/grid.jsgf")
    r = rec.recognise("s1-bbie8n", grid_audio["bbie8n"])  # a clip of the test set
    assert r.text == words_from_id("bbie8n") and r.path == "grammar" and r.confidence > 0.5
    assert r.phones[1:4] and [p.symbol for p in r.phones][1:4] == ["b", "ih", "n"]


def test_lm_mode_words_and_its_fallback(grid_audio):
    x = grid_audio["bgaa6n"]
    r = Recogniser("lm").recognise("u", x)
    assert r.path == "lm" and r.words and all("_" not in w for w in r.text)
    # A posterior no recognition reaches: every piece takes the phone loop, and says why.
    f = Recogniser("lm", min_confidence=1.01).recognise("u", x)
    assert f.path == "allphone" and f.fallback and "mean word posterior" in f.reason
    with pytest.raises(RecogniseError, match="the phone-loop fallback is off"):
        Recogniser("lm", fallback=False, min_confidence=1.01).recognise("u", x)


def test_long_recording_is_cut_and_joined(grid_audio, tmp_path):
    """Four GRID clips in a row (12 s) in pieces of at most 5 s: one time axis, the words of all."""
    from conftest import ROOT

    ids = ["bbie8n", "bgaa6n", "lwae8n", "pbio7a"]
    x = np.concatenate([grid_audio[i] for i in ids])
    words = (ROOT / "local/grid/grid_words.txt").read_text().split()
    seen = []
    r = Recogniser("grammar", words=words).recognise("u", x, max_piece=5.0, progress=lambda *a: seen.append(a))
    assert len(r.pieces) >= 3 and len(seen) == len(r.pieces) and seen[-1][:2] == (len(r.pieces), len(r.pieces))
    assert r.phones[0].start == 0 and r.phones[-1].end == pytest.approx(len(x) // 160 / 100)
    assert all(a.end == pytest.approx(b.start) for a, b in zip(r.phones, r.phones[1:]))
    assert [p.symbol for p in r.phones].count("sil") == 2  # the pieces' silences are pauses inside
    ref = [w for i in ids for w in words_from_id(i)]
    assert error_rate({"u": ref}, {"u": r.text})["rate"] < 0.5
    write_wav(tmp_path / "long.wav", x, RATE)


def test_a_piece_of_pause_alone_is_silence_and_gaps_become_pauses():
    """A recording whose middle piece holds no speech: that piece is not decoded, and the phones
    still tile the recording."""
    x = bursts([(0.2, False), (1.5, True), (6.0, False), (1.5, True), (0.2, False)])
    r = Recogniser("allphone").recognise("u", x, max_piece=3.0)
    assert "silence" in [p["path"] for p in r.pieces] and r.path == "allphone"
    assert all(a.end == pytest.approx(b.start) for a, b in zip(r.phones, r.phones[1:]))
    assert r.phones[-1].end == pytest.approx(len(x) // 160 / 100)
    assert max(p.end - p.start for p in r.phones if p.symbol == "sp") > 3.0
    gap = join_pieces([(0.0, [Segment(0, 0.5, "b")], []), (1.0, [Segment(0, 0.5, "n")], [])], end=1.5)[0]
    assert [p.symbol for p in gap] == ["b", "sp", "n"] and gap[1] == Segment(0.5, 1.0, "sp")


def test_results_show_each_recognition_mode_beside_the_transcript(tmp_path):
    from vsynth.scoring.report import seed_systems, write_results

    def s(c):
        return {k: {"mean": c, "std": 0.1} for k in ("correlation", "rmse", "rmse_centred", "gv_ratio")}

    scores = {"PHDV_matched": s(0.773), "PHDV_matched_asr_grammar": s(0.752), "PHDV_matched_asr_allphone": s(0.589)}
    rec = {
        "grammar": {
            "wer": {"rate": 0.153},
            "per": {"rate": 0.108},
            "fallback_share": 0.0,
            "boundaries": {"matched_share": 0.907, "mean_abs_diff_ms": 1.3, "within_tolerance": 0.992},
        },
        "allphone": {
            "wer": None,
            "per": {"rate": 0.661},
            "fallback_share": 0.0,
            "boundaries": {"matched_share": 0.353, "mean_abs_diff_ms": 24.0, "within_tolerance": 0.88},
        },
    }
    by_name = {s.name: s for s in seed_systems()}
    assert by_name["PHDV_matched_asr_grammar"].recognition == "grammar" and by_name["D"].recognition == "-"
    write_results(scores, tmp_path / "R.md", 50, recognition=rec)
    text = (tmp_path / "R.md").read_text()
    section = text.split("## From audio alone")[1]
    rows = [ln for ln in section.splitlines() if ln.startswith("| PHDV_matched")]
    assert len(rows) == 3 and "forced-aligned" in rows[0] and "0.773" in rows[0]
    assert "GRID grammar (JSGF) | 15.3% | 10.8% | 90.7% | 1.3 | 99.2% | 0.0% | 0.752" in rows[1]
    assert "phone loop (allphone) | - (no words) | 66.1%" in rows[2] and "0.589" in rows[2]
    assert len({ln.count("|") for ln in rows + [section.splitlines()[4]]}) == 1  # every row as wide as the header
    assert "_asr_" not in text.split("## From audio alone")[0] and "## Other systems" not in text

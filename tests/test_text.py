"""The text front end, the letter-to-sound model, the phone duration model and the warp that scores
text-only synthesis."""

from __future__ import annotations

import socket
import string
import subprocess
import sys

import numpy as np
import pytest

from vsynth.data.ctm import Segment
from vsynth.phones import CMUDICT_PHONES, PHONES
from vsynth.text.normalise import MAJOR, MINOR, TextError, normalise

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]

NORMALISATION = [  # typed text -> words, with "|," after a word for a minor break and "|." for a major one
    ("The quick brown fox jumps over the lazy dog.", "the quick brown fox jumps over the lazy dog"),
    ("Call me at 3 pm on May 5th, 2027!", "call me at three p m on may fifth|, twenty twenty seven"),
    ("It costs $12.50 or £3.", "it costs twelve dollars and fifty cents or three pounds"),
    ("$1 and €1.01", "one dollar and one euro and one cent"),
    ("1,250 people; -3.5 degrees", "one thousand two hundred and fifty people|, minus three point five degrees"),
    ("In 1999, 2000 and 2005.", "in nineteen ninety nine|, two thousand and two thousand and five"),
    ("the 1st, 2nd, 3rd and 22nd", "the first|, second|, third and twenty second"),
    ("at 3:30 or 4:00 pm, not 7:05", "at three thirty or four p m|, not seven oh five"),
    ("50% of 8", "fifty percent of eight"),
    (
        "Dr. Smith met Mr. Jones at No. 10 Downing St. today",
        "doctor smith met mister jones at number ten downing street today",
    ),
    ("St. Paul, e.g. the BBC and the U.S.", "saint paul|, for example the b b c and the u s"),
    ("Hello... world? Yes! Fine.", "hello|, world|. yes|. fine"),
    ("Café naïve – “quoted” don't", "cafe naive|, quoted don't"),
    ("rock & roll", "rock and roll"),
    ("bin blue at f two now", "bin blue at f two now"),
    ("  WELL,   well ,well  ", "well|, well|, well"),
    # dates: ISO, day/month/year (the locale rule), month/day/year where only that reads, written forms
    ("Due 2025-12-05.", "due the fifth of december twenty twenty five"),
    ("on 12/05/2025 or 12.05.25", "on the twelfth of may twenty twenty five or the twelfth of may twenty five"),
    ("by 12/25/2025, not 31/02/2025", "by the twenty fifth of december twenty twenty five|, not three one zero two two "
     "zero two five"),
    ("5 May 2027 and May 5, 2027 or Dec. 5th", "the fifth of may twenty twenty seven and may fifth|, twenty twenty "
     "seven or december fifth"),
    ("May I go in May?", "may i go in may"),
    # digit strings read digit by digit, zeros kept; ranges; decimals and thousands
    ("Call 555-0199 or 555-123-4567.", "call five five five zero one nine nine or five five five one two three four "
     "five six seven"),
    ("+44 20 7946 0958 or (020) 7946 0958", "plus four four two zero seven nine four six zero nine five eight or zero "
     "two zero seven nine four six zero nine five eight"),
    ("agent 007, room 05", "agent zero zero seven|, room zero five"),
    ("3-5 or 3\u20135 times, 1990-1995",
     "three to five or three to five times|, nineteen ninety to nineteen ninety five"),
    ("3.5 kilos, 1,000 people, 0.5 litres", "three point five kilos|, one thousand people|, zero point five litres"),
]


def _render(sent) -> str:
    return " ".join(w + {MINOR: "|,", MAJOR: "|."}.get(sent.breaks.get(i), "") for i, w in enumerate(sent.words))


@pytest.mark.parametrize("text,expected", NORMALISATION)
def test_normalisation_table(text, expected):
    assert _render(normalise("u1", text, known_word=lambda w: w != "bbc")) == expected


@pytest.mark.parametrize(
    "text,message",
    [
        ("", "no words to say"),
        ("   ", "no words to say"),
        ("...!?", "no words to say"),
        ("-- , ;", "no words to say"),
        ("Привет мир", "unsupported character 'П' (U+041F CYRILLIC CAPITAL LETTER PE)"),
        ("你好", "U+4F60"),
        ("hello 😀", "U+1F600"),
        ("a ~ b", "unsupported character '~'"),
    ],
)
def test_normalisation_errors_name_the_sentence(text, message):
    with pytest.raises(TextError) as e:
        normalise("s1-line-0007", text)
    assert "sentence s1-line-0007" in str(e.value) and message in str(e.value)


def test_read_sentences(tmp_path):
    from vsynth.text.frontend import SentenceFileError, read_sentences

    f = tmp_path / "s.txt"
    f.write_text("Hello there.\n\nGood bye!\n\n")  # blank lines (a trailing one too) are skipped
    assert read_sentences(f, False, "s1-s") == [
        ("s1-s-0001", "Hello there.", f"{f}:1"), ("s1-s-0003", "Good bye!", f"{f}:3")
    ]
    f.write_text("u2 Hello there.\n   \nu1 Good bye!\n")
    assert [r[:2] for r in read_sentences(f, True, "x")] == [("u2", "Hello there."), ("u1", "Good bye!")]
    # An id prefix from a file name with spaces in it is made of id characters.
    assert read_sentences(f, False, "s1-my sentences (v2)")[0][0] == "s1-my_sentences__v2_-0001"
    # Every bad line in one pass, each with its file, line and id.
    f.write_text("u1 Hello.\nu2\nu1 Bye.\nu/1 Hi.\n\nu3 Fine.\nu3 Again.\n")
    with pytest.raises(SentenceFileError) as e:
        read_sentences(f, True, "s1-s")
    assert e.value.problems == [
        f"{f}:2: sentence u2 is empty",
        f"{f}:3: sentence u1: utterance id u1 given twice (first on line 1)",
        f"{f}:4: bad utterance id 'u/1' (letters, digits, '_', '-', '.')",
        f"{f}:7: sentence u3: utterance id u3 given twice (first on line 6)",
    ]
    f.write_text("\n\n")
    with pytest.raises(TextError, match="no sentences"):
        read_sentences(f, False, "s1-s")


def test_unknown_words_are_spelt_only_when_capitals_or_unpronounceable():
    from vsynth.text.lexicon import cmudict
    from vsynth.text.normalise import pronounceable

    d = cmudict()
    assert "blorpax" not in d and "fnurk" not in d and "nasa" in d
    words = normalise("u", "The fnurk and the Zanthor read XKCD, xkcd, mvp and NASA at BLORPAX.", d.__contains__).words
    assert words == "the fnurk and the zanthor read x k c d x k c d m v p and nasa at b l o r p a x".split()
    assert pronounceable("fnurk") and pronounceable("rhythm") and pronounceable("strengths")
    assert not pronounceable("xkcd") and not pronounceable("mvp") and not pronounceable("tchtchk")


def test_letter_to_sound_is_not_trained_on_spelt_acronyms():
    """CMUdict spells acronyms (fbi EH F B IY AY): trained on them, letter to sound spelt the start of
    an unknown word that begins as one does (fnurk EH F EH N ER K)."""
    from vsynth.text.g2p import cmudict_entries, spells_out
    from vsynth.text.lexicon import cmudict

    d = cmudict()
    letters = {c: [p.rstrip("012") for p in d[c][0]] for c in string.ascii_lowercase}
    assert spells_out("fbi", d["fbi"][0], letters) and spells_out("nba", d["nba"][0], letters)
    assert not spells_out("appeal", d["appeal"][0], letters) and not spells_out("beat", d["beat"][0], letters)
    entries = cmudict_entries()
    assert "fbi" not in entries and "nba" not in entries and "appeal" in entries
    assert entries["fnma"] == [d["fnma"][1]]  # its spelling left out, "fannie mae" kept
    assert 100 < len([w for w in d if w.isalpha() and w not in entries]) < 400


# --- letter to sound ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def no_network():
    """Every connection attempt fails: nothing here may reach the network."""
    real = socket.socket.connect

    def refuse(self, *args, **kwargs):
        raise AssertionError(f"network access attempted: {args}")

    socket.socket.connect = refuse
    yield
    socket.socket.connect = real


@pytest.fixture(scope="module")
def g2p_model(no_network, tmp_path_factory):
    from vsynth.text.g2p import cmudict_entries, load_g2p, split_heldout, train_g2p

    entries = cmudict_entries()
    train, held = split_heldout(sorted(entries), 0.02, 0)
    keep = np.random.default_rng(1).permutation(len(train))[:4000]
    model = train_g2p({train[i]: entries[train[i]] for i in keep}, 5, 6, 8, 2, log=lambda m: None)
    path = tmp_path_factory.mktemp("g2p") / "g2p.npz"
    model.save(path)
    return model, load_g2p(path), entries, held


def test_g2p_pronounces_any_alphabetic_word_offline(g2p_model):
    model, loaded, _, _ = g2p_model
    rng = np.random.default_rng(0)
    words = ["snorblewick", "vsynth", "zxqj", "a", "q", "aaaaaaaaaaaaaaaaaaaaaaaaa", "o'flannagan", "grimble's"]
    words += ["".join(rng.choice(list(string.ascii_lowercase), rng.integers(1, 15))) for _ in range(200)]
    stressed = {p.upper() + s for p in CMUDICT_PHONES for s in ("", "0", "1", "2")}
    for w in words:
        pron = model.pronounce(w)
        assert pron and set(pron) <= stressed, (w, pron)
        assert loaded.pronounce(w) == pron  # the saved model is the same model
    assert model.pronounce("Snorblewick") == model.pronounce("snorblewick")
    with pytest.raises(ValueError, match="not a word of letters"):
        model.pronounce("abc1")


def test_g2p_learns_cmudict(g2p_model):
    from vsynth.text.g2p import edit_distance, evaluate

    model, _, entries, held = g2p_model
    scores = evaluate(model, entries, held[:300])
    # A 4,000-word model: far from the full one (about 25% / 6%), far better than chance.
    assert scores["stressless"]["per"] < 0.3 and scores["stressless"]["wer"] < 0.8, scores
    assert scores["stressed"]["per"] >= scores["stressless"]["per"]
    assert edit_distance(list("kitten"), list("sitting")) == 3 and edit_distance([], ["a"]) == 1
    assert evaluate(model, entries, held[:60], jobs=2) == evaluate(model, entries, held[:60], jobs=1)


def test_fast_cmudict_is_the_package_dictionary_word_for_word():
    import cmudict

    from vsynth.labels.context import StressLexicon
    from vsynth.text.lexicon import Pronunciations
    from vsynth.text.lexicon import cmudict as fast

    full = cmudict.dict()
    ours = fast()
    assert len(ours) == len(full) and list(ours) == list(full)
    assert all(ours[w] == prons for w, prons in full.items())  # variants in order, phones stressed
    assert "zebra" in ours and "xqzv" not in ours and ours.get("xqzv") is None
    ours["read"].append(["X"])  # each lookup is fresh: a caller's change stays its own
    assert ours["read"] == full["read"]
    small = Pronunciations("ab  AE1 B\nab(2)  EY1 B IY1 # an abbreviation\ncd  S IY1 D IY1\n")
    assert dict(small) == {"ab": [["AE1", "B"], ["EY1", "B", "IY1"]], "cd": [["S", "IY1", "D", "IY1"]]}
    # A pronunciation given first for one word, the dictionary's for every other.
    lex = StressLexicon({"record": ["R", "EH2", "K", "AO1", "R", "D"]})
    assert lex.stress("Record", ["r", "eh", "k", "ao", "r", "d"]) == [2, 1]
    assert lex.stress("record", ["r", "eh", "k", "er", "d"]) == [1, 0]  # CMUdict's noun
    assert StressLexicon().stress("record", ["r", "eh", "k", "ao", "r", "d"]) == [0, 1]  # and its verb


def test_g2p_alignment_finds_many_to_one_chunks():
    from vsynth.text.g2p import align

    pairs = [
        ("box", ["B", "AA1", "K", "S"]),
        ("fox", ["F", "AA1", "K", "S"]),
        ("ox", ["AA1", "K", "S"]),
        ("bob", ["B", "AA1", "B"]),
        ("bake", ["B", "EY1", "K"]),
        ("fake", ["F", "EY1", "K"]),
        ("kay", ["K", "EY1"]),
        ("ok", ["OW1", "K"]),
        ("oak", ["OW1", "K"]),
    ] * 5
    seqs = align(pairs, 10, log=lambda m: None)
    assert seqs[0] == [("b", "B"), ("o", "AA1"), ("x", "K|S")]
    assert seqs[4] == [("b", "B"), ("a", "EY1"), ("k", "K"), ("e", "_")]


def test_frontend_untimed_sequence_and_lexicon(g2p_model, tmp_path):
    from vsynth.text.frontend import Frontend, Lexicon

    model, *_ = g2p_model
    path = tmp_path / "g2p.npz"
    model.save(path)
    fe = Frontend(Lexicon(path), 0.15, 0.3)
    sent = fe.sentence("u1", "Hello, snorblewick world. Bye")
    phones, words, prons = fe.untimed(sent)
    symbols = [p.symbol for p in phones]
    assert symbols[0] == symbols[-1] == "sil" and symbols.count("sp") == 2
    assert [w.symbol for w in words] == ["hello", "snorblewick", "world", "bye"]
    assert prons["hello"] == (["HH", "AH0", "L", "OW1"], "cmudict") and prons["snorblewick"][1] == "g2p"
    pauses = [p.end - p.start for p in phones if p.symbol == "sp"]
    assert pauses == pytest.approx([0.15, 0.3])  # minor after "hello", major after "world"
    assert all(p.symbol in PHONES for p in phones)
    for w in words:  # each word spans its phones
        assert any(abs(p.start - w.start) < 1e-9 for p in phones) and any(abs(p.end - w.end) < 1e-9 for p in phones)
    with pytest.raises(TextError, match="sentence u2: 'snorblewick' is not in CMUdict and there is no letter-to-sound"):
        Frontend(Lexicon(None)).untimed(fe.sentence("u2", "a snorblewick"))


def test_frontend_command_writes_nothing_on_a_bad_line(tmp_path):
    good = tmp_path / "good.txt"
    good.write_text("u1 Hello world.\nu2 Call me at 3 pm.\n")
    out = tmp_path / "data"
    cmd = [sys.executable, "-m", "vsynth.bin.text_frontend", "--speaker", "s1", "--ids", "true"]
    ok = subprocess.run([*cmd, str(good), str(out)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert (out / "text").read_text() == "u1 hello world\nu2 call me at three p m\n"
    assert (out / "untimed/phones.ctm").read_text().startswith("u1 1 0.00 0.10 sil\nu1 1 0.10 0.10 hh\n")
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = tmp_path / "bad.txt"
    long_line = " ".join(["word"] * 400)
    bad.write_text(f"u1 Hello.\nu2 ?!\nu3 Привет\nu4 {long_line}\n")
    proc = subprocess.run([*cmd, str(bad), str(out)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert f"{bad}:2: sentence u2: no words to say" in proc.stderr
    assert f"{bad}:3: sentence u3: unsupported character" in proc.stderr
    assert f"2 bad line(s) in {bad}; nothing written" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


# --- durations -------------------------------------------------------------------------------------


def _planted_labels(root, n_utts: int, seed: int):
    """Label dirs of random word strings where a word's last phone lasts three times its phone's base
    duration: context the per-phone mean cannot see."""
    from vsynth.labels.context import StressLexicon, build_structure, full_context_labels

    rng = np.random.default_rng(seed)
    lexicon = StressLexicon()
    vocab = {
        "bin": "b ih n",
        "blue": "b l uw",
        "at": "ae t",
        "nine": "n ay n",
        "set": "s eh t",
        "now": "n aw",
        "lay": "l ey",
        "green": "g r iy n",
        "soon": "s uw n",
        "place": "p l ey s",
    }
    base = {p: 4 + (i % 7) for i, p in enumerate(CMUDICT_PHONES)}
    scp = []
    (root / "lab").mkdir(parents=True)
    for k in range(n_utts):
        utt = f"s1-u{k:03d}"
        words = list(rng.choice(sorted(vocab), rng.integers(3, 7)))
        t, phones, wsegs = 0, [Segment(0.0, 0.2, "sil")], []
        t = 20
        for w in words:
            ph = vocab[w].split()
            start = t
            for i, p in enumerate(ph):
                d = base[p] * (3 if i == len(ph) - 1 else 1) + int(rng.integers(0, 2))
                phones.append(Segment(t / 100, (t + d) / 100, p))
                t += d
            wsegs.append(Segment(start / 100, t / 100, w))
        phones.append(Segment(t / 100, (t + 20) / 100, "sil"))
        st = build_structure(utt, phones, wsegs, words, lexicon)
        path = root / "lab" / f"{utt}.lab"
        path.write_text("\n".join(full_context_labels(st)) + "\n")
        scp.append(f"{utt} {path}\n")
    (root / "labels.scp").write_text("".join(scp))
    (root / ".done").touch()
    return root


def test_duration_model_beats_the_per_phone_mean_on_planted_context(tmp_path):
    from vsynth.duration.model import evaluate, load_duration_config, load_duration_model, train

    tr = _planted_labels(tmp_path / "train", 120, 0)
    dv = _planted_labels(tmp_path / "dev", 20, 1)
    te = _planted_labels(tmp_path / "test", 30, 2)
    from vsynth.duration.model import read_label_dir

    config = load_duration_config(ROOT / "conf/duration.yaml")
    config.max_epochs, config.patience = 40, 10
    q = ROOT / "conf/questions/questions_vsynth.hed"
    model, history = train(config, q, read_label_dir(tr), read_label_dir(dv), log=lambda m: None)
    scores = evaluate(model, read_label_dir(te))
    assert scores["dnn"]["rmse_ms"] < 0.5 * scores["baseline"]["rmse_ms"], scores
    assert scores["dnn"]["correlation_speech"] > 0.9 > scores["baseline"]["correlation_speech"], scores
    model.save(tmp_path / "duration.pt")
    again = load_duration_model(tmp_path / "duration.pt", tmp_path)
    u = next(iter(read_label_dir(te).values()))
    assert np.allclose(again.predict_frames(u), model.predict_frames(u))


def test_duration_inputs_ignore_the_dv_field():
    from vsynth.duration.model import Featuriser

    f = Featuriser(ROOT / "conf/questions/questions_vsynth.hed")
    a = "x^sil-b+ih=n@1_3/A:x^x-x+x=x@x/B:1-3@1-1&1-6/C:1@1-6/D:6-6@1-1/E:6-6-1"
    b = "x^sil-b+ih=n@1_3/A:dv3^dv9-dv1+dv2=dv7@4/B:1-3@1-1&1-6/C:1@1-6/D:6-6@1-1/E:6-6-1"
    from vsynth.duration.model import _DV_FIELD

    assert np.array_equal(f.raw([_DV_FIELD.sub("", a)], "a"), f.raw([_DV_FIELD.sub("", b)], "b"))


def test_timed_segments_round_cumulatively_and_keep_floors():
    from vsynth.duration.model import timed_segments

    segs = timed_segments(["sil", "b", "sp", "ih"], np.array([10.4, 3.3, 2.0, 3.3]), np.array([0, 0, 0.15, 0]), 100)
    assert [round(s.start * 100) for s in segs] == [0, 10, 14, 29]
    assert round(segs[-1].end * 100) == 32 and round((segs[2].end - segs[2].start) * 100) == 15


# --- warping ---------------------------------------------------------------------------------------


def test_warp_maps_the_phone_boundaries():
    from vsynth.duration.warp import anchors, match, warp

    assert match(list("abcd"), list("abxd")) == [(0, 0), (1, 1), (3, 3)]
    ref = [Segment(0.0, 0.2, "sil"), Segment(0.2, 0.5, "b"), Segment(0.5, 0.6, "ih"), Segment(0.6, 0.8, "sil")]
    hyp = [
        Segment(0.0, 0.1, "sil"),
        Segment(0.1, 0.2, "b"),
        Segment(0.2, 0.3, "sp"),
        Segment(0.3, 0.5, "ih"),
        Segment(0.5, 0.6, "sil"),
    ]
    xs, ys = anchors(hyp, ref, 0.6, 0.8)
    assert (np.diff(xs) > 0).all() and (np.diff(ys) > 0).all()
    assert np.interp(0.2, ys, xs) == pytest.approx(0.1) and np.interp(0.5, ys, xs) == pytest.approx(0.2)
    # A ramp that marks each synthesis frame's time comes out at the mapped times.
    feats = (np.arange(60, dtype=np.float32)[:, None] + 0.5) / 100 * np.ones((1, 3), np.float32)
    out = warp(feats, hyp, ref, 80, 100.0)
    assert out.shape == (80, 3)
    t_ref = (np.arange(80) + 0.5) / 100
    assert np.allclose(out[:, 0], np.clip(np.interp(t_ref, ys, xs), 0.005, 0.595), atol=1e-5)
    same = warp(feats, hyp, hyp, 60, 100.0)
    assert np.allclose(same, feats, atol=1e-5)  # its own timing: unchanged
    stretched = warp(feats, hyp, ref, 80, 100.0, phones=False)
    assert np.allclose(stretched[:, 0], np.clip(t_ref * 0.75, 0.005, 0.595), atol=1e-5)


def _synthetic_speaker(root):
    """A duration model trained on the synthetic corpus's speaker (300 sentences of 7-10 words,
    per-phone durations with stress and phrase-final lengthening), and the corpus dir."""
    from vsynth.duration.model import label_utterance, load_duration_config, train
    from vsynth.labels.context import StressLexicon, build_structure, full_context_labels
    from vsynth.synthetic.corpus import load_config, plan_corpus

    corpus = root / "corpus"
    utts = plan_corpus(load_config(num_utts=300, seed=0), corpus)
    split = {u: name for name in ("train", "dev") for u in (corpus / f"{name}.list").read_text().split()}
    lexicon = StressLexicon()
    sets = {"train": {}, "dev": {}}
    for u in utts:
        if u.utt in split:
            st = build_structure(u.utt, u.phones, u.word_segments, u.text.split(), lexicon)
            sets[split[u.utt]][u.utt] = label_utterance(u.utt, full_context_labels(st))
    config = load_duration_config(ROOT / "conf/duration.yaml")
    q = ROOT / "conf/questions/questions_vsynth.hed"
    model, _ = train(config, q, sets["train"], sets["dev"], log=lambda m: None)
    return model, corpus


def test_typed_sentences_of_any_length_keep_the_speakers_rate(tmp_path):
    """The length sweep (vsynth.duration.sweep, the code of steps/time_text.sh) on the synthetic
    speaker: sentences of 4 to 128 words of its own vocabulary, drawn at random (not its grammar's
    seven to ten), each within 20% of the speaker's words per minute and of its per-phone pace.
    Before issue 39 the positions and counts of a long sentence extrapolated: 128 words came out at
    a small fraction of the rate."""
    from vsynth.duration.sweep import LENGTHS, by_length, run_sweep, speaker_rate, sweep_sentences
    from vsynth.synthetic.text import DEFAULT_SLOTS
    from vsynth.text.frontend import Frontend, Lexicon

    model, corpus = _synthetic_speaker(tmp_path)
    speaker = speaker_rate(corpus / "phones.ctm", corpus / "words.ctm")
    words = sorted({w for slot in DEFAULT_SLOTS.values() for w in slot})
    rows = run_sweep(Frontend(Lexicon(None)), model, sweep_sentences(words, LENGTHS, per_length=5))
    results = by_length(rows)
    assert list(results) == list(LENGTHS)
    for n, r in results.items():
        assert abs(r["wpm"] / speaker["wpm"] - 1) <= 0.2, (n, r, speaker)
        assert abs(r["phone_mean_ratio"] - 1) <= 0.2, (n, r)
    # What lay outside the training range is counted and named: a 128-word sentence's counts.
    assert results[128]["clipped"] == 1.0 and results[8]["clipped"] < 1.0
    from vsynth.duration.model import label_utterance
    from vsynth.labels.context import StressLexicon, build_structure, full_context_labels

    frontend = Frontend(Lexicon(None))
    sent = frontend.sentence("u", " ".join(words[:40]))
    phones, wsegs, _ = frontend.untimed(sent)
    u = label_utterance("u", full_context_labels(build_structure("u", phones, wsegs, sent.words, StressLexicon())))
    frames, outside, detail = model.predict(u)
    assert outside.all() and "utt_words 40 > " in detail and len(frames) == len(phones)

"""The embedded synthetic corpus: configuration, text, articulation, rendering, determinism."""

import hashlib
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run

from vsynth.data.ctm import Segment, read_ctm
from vsynth.landmarks import read_pts
from vsynth.phones import CMUDICT_PHONES
from vsynth.synthetic.articulation import APERTURE, PROTRUSION, SPREAD, articulate, phone_centre_values
from vsynth.synthetic.corpus import load_config, plan_corpus, render_corpus, render_frames
from vsynth.synthetic.face import LIP, SKIN
from vsynth.synthetic.text import Lexicon, SyntheticConfigError, assign_durations, make_sentences

BILABIAL_MAX_APERTURE = 0.1  # lips closed at the centre of p, b, m
OPEN_VOWEL_MIN_APERTURE = 0.5  # lips open at the centre of aa, ae, ao


@pytest.fixture(scope="module")
def planned():
    import random

    utts = make_sentences(60, seed=7, lexicon=Lexicon())
    rng = random.Random(8)
    for u in utts:
        assign_durations(u, rng)
    return utts


def test_every_phone_occurs_in_a_small_corpus():
    utts = make_sentences(20, seed=3, lexicon=Lexicon())
    seen = {p for u in utts for w in u.words for p in w.phones}
    assert seen == set(CMUDICT_PHONES)


def test_some_sentences_have_pauses(planned):
    pauses = [u for u in planned if any(s.symbol == "sp" for s in u.phones)]
    assert 0 < len(pauses) < len(planned)


def test_durations_are_quantised_and_contiguous(planned):
    for u in planned:
        assert u.phones[0].start == 0 and u.phones[0].symbol == "sil" and u.phones[-1].symbol == "sil"
        for a, b in zip(u.phones, u.phones[1:]):
            assert a.end == b.start
        assert all(round(s.start * 100) == pytest.approx(s.start * 100) for s in u.phones)
        assert all(s.end - s.start >= 0.03 - 1e-9 for s in u.phones)


def test_phrase_final_lengthening(planned):
    final, medial = [], []
    for u in planned:
        last_word_start = [s for s in u.word_segments if s.symbol not in ("sil", "sp")][-1].start
        for s in u.phones:
            if s.symbol in ("sil", "sp"):
                continue
            (final if s.start >= last_word_start else medial).append(s.end - s.start)
    assert np.mean(final) > 1.2 * np.mean(medial)


def test_bilabials_close_the_lips(planned):
    values = [v for u in planned for p, v in phone_centre_values(u.phones, APERTURE) if p in ("p", "b", "m")]
    assert len(values) > 20
    assert max(values) < BILABIAL_MAX_APERTURE


def test_open_vowels_open_the_lips(planned):
    values = [v for u in planned for p, v in phone_centre_values(u.phones, APERTURE) if p in ("aa", "ae", "ao")]
    assert len(values) > 20
    assert min(values) > OPEN_VOWEL_MIN_APERTURE


def test_coarticulation_same_phone_differs_by_context():
    def centre_of_s(next_vowel):
        phones = [
            Segment(0.0, 0.3, "sil"),
            Segment(0.3, 0.39, "s"),
            Segment(0.39, 0.52, next_vowel),
            Segment(0.52, 0.8, "sil"),
        ]
        return articulate(phones, np.array([0.345]))[0]

    before_uw, before_iy = centre_of_s("uw"), centre_of_s("iy")
    assert before_uw[PROTRUSION] - before_iy[PROTRUSION] > 0.15  # anticipatory rounding
    assert before_iy[SPREAD] - before_uw[SPREAD] > 0.3


def test_bad_configuration_is_rejected(tmp_path):
    with pytest.raises(SyntheticConfigError, match="word 'zzyzxq' is not in the CMUdict dictionary"):
        load_config(slots={"det": ["the"], "noun": ["zzyzxq"]}, templates=[["det", "noun"]])
    with pytest.raises(SyntheticConfigError, match="num_utts must be a positive integer"):
        load_config(num_utts=0)
    for rate in (0, -25.0):
        with pytest.raises(SyntheticConfigError, match="frame_rate must be a positive number"):
            load_config(frame_rate=rate)
    conf = tmp_path / "c.yaml"
    conf.write_text("num_utts: 3\nframes_per_second: 25\n")
    with pytest.raises(SyntheticConfigError, match="unknown setting\\(s\\) frames_per_second"):
        load_config(conf)
    proc = run(
        [
            str(ROOT / ".venv/bin/python"),
            "-m",
            "vsynth.bin.synthetic_corpus",
            "plan",
            "--num-utts",
            "0",
            str(tmp_path / "c"),
        ],
        tmp_path,
        check=False,
    )
    assert proc.returncode == 1 and "num_utts must be a positive integer" in proc.stderr


def _lip_side(pixel: np.ndarray) -> str:
    """Classify a rendered pixel as skin or not (lip, mouth, teeth) by its colour."""
    d_skin = np.abs(pixel - SKIN * np.clip(pixel[2] / SKIN[2], 0.7, 1.3)).sum()
    d_lip = np.abs(pixel - LIP * 0.95).sum()
    return "skin" if d_skin < d_lip else "mouth"


def test_landmarks_coincide_with_rendered_lips(planned):
    config = load_config(num_utts=1)
    phones = planned[0].phones
    r = render_frames(phones, config, index=0)
    checked = 0
    for k in range(0, len(r.frames), 7):
        img = r.frames[k].astype(float)
        pts = r.landmarks[k]
        outer = pts[0:12]
        centre = outer.mean(axis=0)
        for p in outer:
            u = (p - centre) / np.linalg.norm(p - centre)
            out_px = img[int(round(p[1] + 3 * u[1])), int(round(p[0] + 3 * u[0]))]
            in_px = img[int(round(p[1] - 3 * u[1])), int(round(p[0] - 3 * u[0]))]
            assert _lip_side(out_px) == "skin", (k, p)
            assert _lip_side(in_px) == "mouth", (k, p)
            checked += 1
        # Where the mouth is open, the inner lip points lie on the lip/interior boundary.
        if r.articulation[k, APERTURE] > 0.5:
            for p in pts[[13, 14, 15, 17, 18, 19]]:
                below_or_above = np.sign(centre[1] - p[1])
                inside = img[int(round(p[1] + 2.5 * below_or_above)), int(round(p[0]))]
                assert inside[1] < 80 or inside[0] > 190, (k, p, inside)  # dark interior or teeth
    assert checked >= 60


def test_inner_lip_gap_follows_aperture(planned):
    config = load_config(num_utts=1)
    r = render_frames(planned[1].phones, config, index=1, clean=True)
    gap = r.landmarks[:, 18, 1] - r.landmarks[:, 14, 1]
    assert np.corrcoef(gap, r.articulation[:, APERTURE])[0, 1] > 0.99


def _digest(d: Path) -> dict[str, str]:
    return {
        str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*")) if p.is_file()
    }


def test_same_seed_same_bytes_whatever_the_split(tmp_path):
    config = load_config(num_utts=2, seed=5)
    a, b = tmp_path / "a", tmp_path / "b"
    plan_corpus(config, a)
    plan_corpus(config, b)
    render_corpus(a, progress=False)
    utts = (b / "text").read_text().split("\n")
    ids = [line.split()[0] for line in utts if line]
    render_corpus(b, ids[1:], progress=False)  # another order and split, as jobs would do
    render_corpus(b, ids[:1], progress=False)
    da, db = _digest(a), _digest(b)
    assert da == db
    assert sum(k.startswith("video/") for k in da) == 2 and sum(k.startswith("pts/") for k in da) == 6
    c = tmp_path / "c"
    plan_corpus(load_config(num_utts=2, seed=6), c)
    assert (c / "text").read_bytes() != (a / "text").read_bytes()


def test_rendered_corpus_files(tmp_path):
    import av

    d = tmp_path / "corpus"
    plan_corpus(load_config(num_utts=3, seed=2), d)
    render_corpus(d, progress=False)
    ctm = read_ctm(d / "phones.ctm")
    for utt, phones in ctm.items():
        with av.open(str(d / "video" / f"{utt}.mp4")) as c:
            s = c.streams.video[0]
            assert (s.codec_context.name, s.codec_context.width, s.codec_context.height) == ("h264", 360, 288)
            assert float(s.average_rate) == 25.0
            n = sum(1 for _ in c.decode(s))
        lms = np.load(d / "landmarks" / f"{utt}.npy")
        assert lms.shape == (n, 34, 2) and n == int(phones[-1].end * 25 + 1e-6)
        pts = sorted((d / "pts").glob(f"{utt}_*.pts"))
        assert len(pts) == 3
        k = int(pts[0].stem.rsplit("_", 1)[1])
        assert np.allclose(read_pts(pts[0]), lms[k], atol=1e-3)
    assert (d / "config.yaml").is_file() and (d / "words.ctm").is_file()


def test_the_shipped_generator_settings_are_the_code_defaults():
    assert load_config(ROOT / "conf/synthetic.yaml") == load_config()

"""Stage 6: syllabification, question files, the linguistic layer and full-context labels."""

import pytest
from conftest import ROOT

from vsynth.data.ctm import Segment
from vsynth.labels.classes import ACOUSTIC_CLASSES, ACOUSTIC_SOURCE, VISUAL_CLASSES, question_file_text
from vsynth.labels.context import (
    LabelError,
    StressLexicon,
    build_structure,
    dv_labels,
    full_context_labels,
    parse_labels,
)
from vsynth.labels.questions import QuestionFileError, parse_questions
from vsynth.labels.syllabify import syllabify

KNOWN = {
    "pleasant": ("p l eh z ah n t", "p l eh | z ah n t"),
    "yesterday": ("y eh s t er d ey", "y eh | s t er | d ey"),
    "atlas": ("ae t l ah s", "ae t | l ah s"),
    "extra": ("eh k s t r ah", "eh k | s t r ah"),
    "quickly": ("k w ih k l iy", "k w ih | k l iy"),
    "father": ("f aa dh er", "f aa | dh er"),
    "pumpkin": ("p ah m p k ih n", "p ah m p | k ih n"),
    "usually": ("y uw zh ah w ah l iy", "y uw | zh ah | w ah | l iy"),
    "bin": ("b ih n", "b ih n"),
    "singer": ("s ih ng er", "s ih ng | er"),
    "instrument": ("ih n s t r ah m ah n t", "ih n | s t r ah | m ah n t"),
    "again": ("ah g eh n", "ah | g eh n"),
}


@pytest.mark.parametrize("word", sorted(KNOWN))
def test_syllabifier_on_known_words(word):
    phones, expected = KNOWN[word]
    p = phones.split()
    got = " | ".join(" ".join(p[i] for i in s) for s in syllabify(p))
    assert got == expected


def test_question_file_is_current_and_parses():
    path = ROOT / "conf/questions/questions_vsynth.hed"
    assert path.read_text() == question_file_text()
    questions = parse_questions(path)
    classes = [q for q in questions if q.name.startswith("C-") and q.name[2:] in ACOUSTIC_CLASSES]
    assert len(classes) == 57 == len(ACOUSTIC_CLASSES)
    # HTS's classes (its demo's question file, named in the file), not the visual ones, which are a group apart.
    assert "questions_qst001.hed" in ACOUSTIC_SOURCE and ACOUSTIC_SOURCE in path.read_text().splitlines()[0]
    assert {"Fortis_Consonant", "Neither_F_or_L", "Positive_Strident", "Front_Start_Vowel"} <= set(ACOUSTIC_CLASSES)
    assert not set(VISUAL_CLASSES) & set(ACOUSTIC_CLASSES) and "Lip_Closure" in VISUAL_CLASSES
    assert all(members for members in ACOUSTIC_CLASSES.values())  # none emptied by our phone set
    by_name = {q.name: q for q in questions}
    label = "sil^b-ih+n=sp@2_2/A:x^x-dv003+dv007=x@2/B:1-3@1-1&1-6/C:1@1-6/D:6-6@1-1/E:6-6-1"
    assert by_name["C-Vowel"](label) and by_name["C-Front_Vowel"](label) and not by_name["C-Nasal"](label)
    assert by_name["L-b"](label) and by_name["R-n"](label) and by_name["LL-sil"](label) and by_name["RR-sp"](label)
    assert not by_name["C-b"](label) and not by_name["L-sil"](label)


def test_a_question_answers_as_its_anchored_regular_expression():
    """Questions whose patterns are all ``*text*`` are answered by substring tests, the others by the
    regular expression; both answer every label as the anchored expression of the HTK wildcards does,
    over the question file and labels with their fields changed."""
    import random

    from vsynth.labels.questions import parse_question_text

    questions = parse_questions(ROOT / "conf/questions/questions_vsynth.hed")
    questions += parse_question_text(
        'QS "p" {*-aa+*}\nQS "q" {*x*,*-b+*}\nQS "r" {sil^*}\nQS "s" {*/B:?-1@*}\nQS "t" {*}\nQS "u" {x*y,*2_2*}\n'
        'QS "v" {*E:6-6-1}\nQS "w" {*a?*}\n')
    assert sum(q.literals is not None for q in questions) >= 480 and questions[-8].literals == ("-aa+",)
    assert questions[-7].literals == ("x", "-b+") and all(q.literals is None for q in questions[-6:-1])
    rng = random.Random(0)
    base = "sil^b-ih+n=sp@2_2/A:x^x-dv003+dv007=x@2/B:1-3@1-1&1-6/C:1@1-6/D:6-6@1-1/E:6-6-1"
    labels = [base, "xy", "x-aa+y", "", "sil^", "/B:3-1@"]
    for _ in range(300):
        lab = list(base)
        for _ in range(4):
            lab[rng.randrange(len(lab))] = rng.choice("abxy0123456789-+^=@_/:&sil")
        labels.append("".join(lab))
    for q in questions:
        for lab in labels:
            assert q(lab) == (q.regex.match(lab) is not None), (q.name, lab)


@pytest.mark.parametrize(
    "line, message",
    [
        ('QS "C-Vowel" {*-aa+*,*-ae+*', "expected 'QS"),
        ("QS C-Vowel {*-aa+*}", "expected 'QS"),
        ('QS "C-Vowel" {*-aa+*,,*-ae+*}', "empty pattern"),
        ('QS "C-Vowel" {*-aa +*}', "white space"),
        ('QS "L-b" {*^b-*}', "defined twice"),
    ],
)
def test_question_parser_rejects_malformed_lines(tmp_path, line, message):
    hed = tmp_path / "q.hed"
    hed.write_text('# a comment\nQS "L-b" {*^b-*}\n\n' + line + "\n")
    with pytest.raises(QuestionFileError, match=f"q.hed:4: .*{message}"):
        parse_questions(hed)


def _three_words():
    """'bin blue now', with a long pause after 'blue' and the phones at 10 ms."""
    spans = [
        ("sil", 0, 30),
        ("b", 30, 36),
        ("ih", 36, 44),
        ("n", 44, 50),
        ("b", 50, 55),
        ("l", 55, 60),
        ("uw", 60, 72),
        ("sp", 72, 90),
        ("n", 90, 96),
        ("aw", 96, 115),
        ("sil", 115, 140),
    ]
    phones = [Segment(s / 100, e / 100, p) for p, s, e in spans]
    words = [
        Segment(0, 0.3, "sil"),
        Segment(0.3, 0.5, "bin"),
        Segment(0.5, 0.72, "blue"),
        Segment(0.72, 0.9, "sp"),
        Segment(0.9, 1.15, "now"),
        Segment(1.15, 1.4, "sil"),
    ]
    dvs = [
        Segment(0, 0.33, "dv001"),
        Segment(0.33, 0.58, "dv002"),
        Segment(0.58, 0.95, "dv003"),
        Segment(0.95, 1.4, "dv004"),
    ]
    return phones, words, dvs


def test_structure_and_labels_of_a_three_word_utterance():
    phones, words, dvs = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), pause_threshold=0.1, dvs=dvs)
    assert [w.text for w in st.words] == ["bin", "blue", "now"]
    assert [w.phrase for w in st.words] == [0, 0, 1] and st.num_phrases == 2
    assert [len(w.syllables) for w in st.words] == [1, 1, 1]
    assert [w.syllables[0].stress for w in st.words] == [1, 1, 1]
    lines = full_context_labels(st)
    assert len(lines) == len(phones)
    assert lines[0].startswith("0 3000000 x^x-sil+b=ih@x_x/A:x^x-dv001+dv002=dv003@")
    ih = lines[2]
    # Its centre (0.40 s) lies in dv002, which five phones overlap.
    assert ih.startswith("3600000 4400000 sil^b-ih+n=b@2_2/A:x^dv001-dv002+dv003=dv004@5/")
    assert "/B:1-3@1-1&1-2/C:1@1-2/D:2-2@1-2/E:3-3-2" in ih
    now = lines[9]
    assert "sp^n-aw+sil=x@2_1" in now and "/C:1@1-1/D:1-1@2-1/E:3-3-2" in now
    assert "/B:x-x@x-x&x-x/C:x@x-x/D:x-x@x-x" in lines[7]  # the pause


def test_short_pause_does_not_split_and_mismatch_is_named():
    phones, words, _ = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), pause_threshold=0.5)
    assert st.num_phrases == 1
    with pytest.raises(LabelError, match="utterance s1-x: word alignment 'bin blue now' does not match"):
        build_structure("s1-x", phones, words, ["bin", "red", "now"], StressLexicon())


def test_dv_tier_names_each_dv_its_context_and_overlapping_phones():
    phones, words, dvs = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), dvs=dvs)
    lines = dv_labels(st)
    assert lines[0] == "0 3300000 x^x-dv001+dv002=dv003@2"  # sil, b
    assert lines[1] == "3300000 5800000 x^dv001-dv002+dv003=dv004@5"  # b ih n b l
    assert dv_labels(build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon())) == []


def test_labels_parse_back_to_the_structure_they_were_written_from():
    phones, words, dvs = _three_words()
    for threshold in (0.1, 0.5):
        st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), threshold, dvs)
        back = parse_labels("s1-x", full_context_labels(st) + [""], dv_labels(st) + ["  "])  # blank lines: ignored
        assert [(p.start, p.end, p.symbol) for p in back.phones] == [
            (pytest.approx(p.start), pytest.approx(p.end), p.symbol) for p in st.phones
        ]
        assert back.dvs == [type(d)(pytest.approx(d.start), pytest.approx(d.end), d.symbol) for d in st.dvs]
        assert back.num_phrases == st.num_phrases
        assert [(w.phrase, [(x.phones, x.stress) for x in w.syllables]) for w in back.words] == [
            (w.phrase, [(x.phones, x.stress) for x in w.syllables]) for w in st.words
        ]
        assert back.phone_syllable == st.phone_syllable and back.phone_phrase == st.phone_phrase
        # Without the DV tier the phone tier must not claim DVs.
        with pytest.raises(LabelError, match="disagrees with the utterance"):
            parse_labels("s1-x", full_context_labels(st), None)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda lines: lines[:2] + ["garbage"] + lines[3:], "labels.lab:3: utterance s1-x: not a full-context label"),
        (lambda lines: [lines[1]] + [lines[0]] + lines[2:], "labels.lab:2: utterance s1-x: segment times"),
        # A stress mark changed on one phone of a three-phone syllable: the syllable disagrees.
        (lambda lines: lines[:2] + [lines[2].replace("/B:1-3", "/B:0-3")] + lines[3:], "labels.lab:3: .*disagrees"),
        # A phone count that does not hold.
        (lambda lines: lines[:2] + [lines[2].replace("/E:3-3-2", "/E:4-3-2")] + lines[3:], "labels.lab:3: .*disagrees"),
    ],
)
def test_bad_labels_are_named_by_file_line_and_utterance(edit, match):
    phones, words, dvs = _three_words()
    st = build_structure("s1-x", phones, words, ["bin", "blue", "now"], StressLexicon(), dvs=dvs)
    with pytest.raises(LabelError, match=match):
        parse_labels("s1-x", edit(full_context_labels(st)), dv_labels(st), "labels.lab", "labels.dv.lab")
    bad_dv = dv_labels(st)[:1] + ["1 2 dv?"]
    with pytest.raises(LabelError, match="labels.dv.lab:2: utterance s1-x: not a DV label"):
        parse_labels("s1-x", full_context_labels(st), bad_dv, "labels.lab", "labels.dv.lab")


def test_a_phone_centre_on_a_dv_boundary_names_the_same_dv_after_a_round_trip():
    # Times as a CTM gives them (start + duration): 0.1 + 0.2 is 0.30000000000000004, not 0.3.
    phones = [Segment(0.0, 0.1, "sil"), Segment(0.1, 0.1 + 0.2, "b"), Segment(0.3, 0.4, "iy"), Segment(0.4, 0.5, "sil")]
    words = [Segment(0.0, 0.1, "sil"), Segment(0.1, 0.4, "bee"), Segment(0.4, 0.5, "sil")]
    dvs = [Segment(0.0, 0.2, "dv001"), Segment(0.2, 0.35, "dv002"), Segment(0.35, 0.5, "dv003")]
    st = build_structure("s1-y", phones, words, ["bee"], StressLexicon(), dvs=dvs)
    lines = full_context_labels(st)
    assert "/A:x^dv001-dv002+dv003=x@" in lines[1]  # the centre 0.2 s is dv002's start
    back = parse_labels("s1-y", lines, dv_labels(st))
    assert full_context_labels(back) == lines

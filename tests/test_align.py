"""Stage 1: pocketsphinx phone alignment, the 41-symbol mapping, and the recipe step."""

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run

from vsynth.align.sphinx import AlignError, PhoneAligner, boundary_agreement
from vsynth.corpus.grid import read_align, words_from_id
from vsynth.data.ctm import Segment, read_ctm
from vsynth.media import read_audio
from vsynth.phones import PHONE_TO_ID
from vsynth.utils.fileio import read_table


def test_silences_map_to_sil_and_sp():
    entries = [
        ("<sil>", 0, 30, [("SIL", 0, 30)]),
        ("bin", 30, 20, [("B", 30, 5), ("IH", 35, 5), ("N", 40, 10)]),
        ("<sil>", 50, 10, [("SIL", 50, 10)]),
        ("a(2)", 60, 10, [("EY", 60, 10)]),
        ("[NOISE]", 70, 5, [("+NSN+", 70, 5)]),
        ("<sil>", 75, 20, [("SIL", 75, 20)]),
    ]
    al = PhoneAligner._to_segments("u", entries, ["bin", "a"], num_frames=100)
    assert [s.symbol for s in al.phones] == ["sil", "b", "ih", "n", "sp", "ey", "sil"]
    assert al.phones[-1] == Segment(0.70, 1.00, "sil")  # noise + silence merged, padded to the end
    assert [(w.symbol, w.start, w.end) for w in al.words] == [("bin", 0.3, 0.5), ("a", 0.6, 0.7)]
    with pytest.raises(AlignError, match="utterance u: aligned words 'bin a' do not match the transcript 'bin b'"):
        PhoneAligner._to_segments("u", entries, ["bin", "b"], num_frames=100)


def test_boundary_agreement_by_hand():
    ref = {"u": [Segment(0, 1, "sil"), Segment(1.0, 1.5, "bin"), Segment(1.5, 2.0, "blue"), Segment(2.0, 3, "sil")]}
    hyp = {"u": [Segment(1.02, 1.45, "bin"), Segment(1.45, 2.1, "blue")]}
    stats = boundary_agreement(ref, hyp, 0.04)
    # |diffs| = 20, 50, 50, 100 ms
    assert stats["boundaries"] == 4 and stats["mean_abs_diff_ms"] == pytest.approx(55.0)
    assert stats["within_tolerance"] == pytest.approx(0.25)


@pytest.fixture(scope="module")
def aligner():
    return PhoneAligner()


def test_aligns_real_grid_clip(grid, aligner):
    sid = "bbaf2n"
    audio = read_audio(grid / "video" / f"{sid}.mp4")
    al = aligner.align(f"s1-{sid}", audio, words_from_id(sid))
    assert [w.symbol for w in al.words] == words_from_id(sid)
    assert all(s.symbol in PHONE_TO_ID for s in al.phones)
    assert [s.symbol for s in al.phones][1:4] == ["b", "ih", "n"]
    assert al.phones[0].symbol == "sil" and al.phones[-1].symbol == "sil"
    assert al.phones[0].start == 0.0 and al.phones[-1].end == pytest.approx(len(audio) // 160 / 100)
    starts = np.array([s.start for s in al.phones])
    assert np.allclose(starts * 100, np.round(starts * 100))  # 10 ms resolution
    ref = {f"s1-{sid}": read_align(grid / "align" / f"{sid}.align")}
    assert boundary_agreement(ref, {f"s1-{sid}": al.words})["mean_abs_diff_ms"] < 60


def test_alignment_does_not_depend_on_history(grid, aligner):
    def align(sid):
        return aligner.align(sid, read_audio(grid / "video" / f"{sid}.mp4"), words_from_id(sid)).phones

    first = align("bbaf3s")
    align("bbaf2n")
    align("bbaf4p")
    assert align("bbaf3s") == first


def test_wrong_transcript_is_named(grid, aligner):
    audio = read_audio(grid / "video" / "bbaf2n.mp4")
    with pytest.raises(AlignError, match="utterance s1-bbaf2n"):
        aligner.align("s1-bbaf2n", audio, "place red with z nine again please now soon".split())


def _grid_data_dir(recipe: Path, grid: Path, ids) -> Path:
    from vsynth.data.datadir import utt2spk_to_spk2utt
    from vsynth.media import write_wav
    from vsynth.utils.fileio import write_table

    d = recipe / "data" / "mini"
    d.mkdir(parents=True)
    utts = [f"s1-{s}" for s in ids]
    for u, s in zip(utts, ids):
        write_wav(recipe / "wav" / f"{u}.wav", read_audio(grid / "video" / f"{s}.mp4"), 16000)
    write_table(d / "video.scp", [(u, str(grid / "video" / f"{s}.mp4")) for u, s in zip(utts, ids)])
    write_table(d / "wav.scp", [(u, str(recipe / "wav" / f"{u}.wav")) for u in utts])
    write_table(d / "text", [(u, " ".join(words_from_id(s))) for u, s in zip(utts, ids)])
    write_table(d / "utt2spk", [(u, "s1") for u in utts])
    write_table(d / "spk2utt", utt2spk_to_spk2utt({u: "s1" for u in utts}))
    from vsynth.data.ctm import write_ctm

    write_ctm(d / "words.ctm", {u: read_align(grid / "align" / f"{s}.align") for u, s in zip(utts, ids)}, 3)
    return d


def test_align_step_nj1_equals_nj2_and_rerun_is_noop(recipe, grid):
    ids = sorted(p.stem for p in (grid / "video").glob("*.mp4"))[:6]
    d = _grid_data_dir(recipe, grid, ids)
    shutil.copytree(d, recipe / "data" / "mini2")
    for r in (recipe / "data/mini2/wav.scp",):
        r.write_text(r.read_text())
    run(["steps/align_phones.sh", "--nj", "1", "data/mini", "exp/align/mini"], recipe)
    proc = run(["steps/align_phones.sh", "--nj", "2", "data/mini2", "exp/align/mini2"], recipe)
    assert "6 of 6 utterances came through" in proc.stdout
    assert "mean |diff|" in proc.stdout and (recipe / "exp/align/mini2/word_boundaries.json").is_file()
    assert (recipe / "data/mini/phones.ctm").read_bytes() == (recipe / "data/mini2/phones.ctm").read_bytes()
    assert (recipe / "exp/align/mini/words.ctm").read_bytes() == (recipe / "exp/align/mini2/words.ctm").read_bytes()
    assert len(read_ctm(recipe / "data/mini/phones.ctm")) == 6
    assert (recipe / "exp/align/mini2/log/align.2.log").read_text().splitlines()[-1].startswith("# Ended (code 0)")
    again = run(["steps/align_phones.sh", "--nj", "2", "data/mini2", "exp/align/mini2"], recipe)
    assert "up to date; nothing to do" in again.stdout


def test_align_step_names_bad_utterances(recipe, grid):
    ids = sorted(p.stem for p in (grid / "video").glob("*.mp4"))[:3]
    d = _grid_data_dir(recipe, grid, ids)
    # A missing wav and a wrong transcript: 1 of 3 survives, below 95%: the step stops, naming both.
    Path(read_table(d / "wav.scp")[0][1]).unlink()
    text = read_table(d / "text")
    text[1] = (text[1][0], "place red with z nine again please now soon")
    (d / "text").write_text("".join(f"{k} {v}\n" for k, v in text))
    proc = run(["steps/align_phones.sh", "--nj", "2", "data/mini", "exp/align/mini"], recipe, check=False)
    assert proc.returncode != 0
    assert f"s1-{ids[0]} did not come through: " in proc.stderr and "does not exist" in proc.stderr
    assert f"s1-{ids[1]} did not come through: utterance s1-{ids[1]}: " in proc.stderr
    assert not (d / "phones.ctm").exists()


def test_align_step_stops_on_unsorted_input(recipe, grid):
    ids = sorted(p.stem for p in (grid / "video").glob("*.mp4"))[:3]
    d = _grid_data_dir(recipe, grid, ids)
    lines = (d / "wav.scp").read_text().splitlines(True)
    (d / "wav.scp").write_text(lines[1] + lines[0] + lines[2])
    proc = run(["steps/align_phones.sh", "--nj", "1", "data/mini", "exp/align/mini"], recipe, check=False)
    assert proc.returncode != 0 and "wav.scp: not sorted in C order" in proc.stderr

"""Porting: the generic corpus layout, GRID speakers and their test lists, and the corpus choice
that never falls back silently."""

from pathlib import Path

import pytest
from conftest import ROOT, run

from vsynth.corpus.generic import CorpusError, prepare_generic, read_textgrid, split_fraction
from vsynth.corpus.grid import words_from_id
from vsynth.corpus.prepare import prepare_grid
from vsynth.data.ctm import read_ctm
from vsynth.utils.fileio import read_dict


def _textgrid(path: Path, words: list[tuple[float, float, str]], phones=None) -> None:
    from praatio import textgrid
    from praatio.utilities.constants import Interval

    tg = textgrid.Textgrid()
    end = words[-1][1]
    tg.addTier(textgrid.IntervalTier("Words", [Interval(*w) for w in words if w[2]], 0.0, end))
    if phones:
        tg.addTier(textgrid.IntervalTier("phones", [Interval(*p) for p in phones if p[2]], 0.0, end))
    tg.save(str(path), format="short_textgrid", includeBlankSpaces=True)


def _corpus(root: Path, n: int = 10) -> list[str]:
    """A generic corpus of ``n`` items (videos are empty files: the scan does not decode them)."""
    root.mkdir(parents=True, exist_ok=True)
    fids = [f"clip{i:02d}" for i in range(n)]
    for fid in fids:
        (root / f"{fid}.mp4").write_bytes(b"")
        (root / f"{fid}.txt").write_text("Hello, world 2!\n")
        _textgrid(
            root / f"{fid}.TextGrid",
            [(0.0, 0.3, ""), (0.3, 0.7, "hello"), (0.7, 0.8, ""), (0.8, 1.2, "world"), (1.2, 1.5, "two")]
            + [(1.5, 1.8, "")],
            [(0.3, 0.4, "HH"), (0.4, 0.5, "AH0"), (0.5, 0.6, "L"), (0.6, 0.7, "OW1"), (0.8, 1.2, "W"), (1.2, 1.5, "T")],
        )
    return fids


def test_textgrid_words_and_phones_with_silences(tmp_path):
    _corpus(tmp_path / "anna", 1)
    words, phones = read_textgrid(tmp_path / "anna/clip00.TextGrid")  # tier names in any case
    assert [(s.symbol, s.start, s.end) for s in words] == [
        ("sil", 0.0, 0.3),
        ("hello", 0.3, 0.7),
        ("sp", 0.7, 0.8),
        ("world", 0.8, 1.2),
        ("two", 1.2, 1.5),
        ("sil", 1.5, 1.8),
    ]
    assert [s.symbol for s in phones] == ["sil", "hh", "ah", "l", "ow", "sp", "w", "t", "sil"]
    assert phones[0].end == pytest.approx(0.3) and phones[-1].start == pytest.approx(1.5)


def test_generic_corpus_prepared_with_its_alignments_and_bad_items_named(tmp_path):
    root = tmp_path / "anna"
    fids = _corpus(root, 10)
    (root / "clip01.txt").unlink()  # no transcript
    (root / "clip02.txt").write_text("goodbye world two")  # disagrees with its TextGrid
    (root / "clip 03.mp4").write_bytes(b"")  # an id with a space
    (root / "clip 03.txt").write_text("hello")
    _textgrid(root / "clip04.TextGrid", [(0.0, 0.5, "hello")], [(0.0, 0.5, "XX")])  # not a phone
    (root / "clip04.txt").write_text("hello")
    good, bad, summary = prepare_generic(root, tmp_path / "out", "anna", test_fraction=0.2, dev_fraction=0.2, seed=3)
    reasons = dict(bad)
    assert f"missing transcript {root}/clip01.txt" in reasons["anna-clip01"]
    assert "disagree with the transcript" in reasons["anna-clip02"] and "clip02.TextGrid" in reasons["anna-clip02"]
    assert "has characters other than" in reasons["anna-clip 03"]
    assert "clip04.TextGrid" in reasons["anna-clip04"] and "'XX'" in reasons["anna-clip04"]
    assert good == [f"anna-{f}" for f in fids if f not in ("clip01", "clip02", "clip04")]
    text = read_dict(tmp_path / "out/all/text")
    assert text["anna-clip00"] == "hello world two"  # normalised: capitals, punctuation, numbers
    phones = read_ctm(tmp_path / "out/all/phones.ctm")
    assert [s.symbol for s in phones["anna-clip00"]][:3] == ["sil", "hh", "ah"]
    assert summary["alignments"] == {"words": "TextGrid", "phones": "TextGrid"}
    lists = {x: (tmp_path / f"out/{x}.list").read_text().split() for x in ("train", "dev", "test")}
    assert sorted(sum(lists.values(), [])) == good and len(lists["test"]) == 1 and len(lists["dev"]) == 1
    # The same seed gives the same split; another gives another.
    assert split_fraction(good, 0.2, 0.2, 3)["test"] == lists["test"]
    assert any(split_fraction(good, 0.2, 0.2, s)["test"] != lists["test"] for s in range(4, 10))


def test_generic_corpus_given_lists_and_their_errors(tmp_path):
    root = tmp_path / "anna"
    fids = _corpus(root, 8)
    test = tmp_path / "test.list"
    test.write_text("clip00\nanna-clip01\n")  # file ids or utterance ids
    dev = tmp_path / "dev.list"
    dev.write_text("clip02\n")
    prepare_generic(root, tmp_path / "out", "anna", str(test), str(dev))
    assert (tmp_path / "out/test.list").read_text().split() == ["anna-clip00", "anna-clip01"]
    assert (tmp_path / "out/dev.list").read_text().split() == ["anna-clip02"]
    assert len((tmp_path / "out/train.list").read_text().split()) == len(fids) - 3
    test.write_text("clip00\nclip99\n")
    with pytest.raises(CorpusError, match="clip99"):
        prepare_generic(root, tmp_path / "out", "anna", str(test))
    with pytest.raises(CorpusError, match="speaker id"):
        prepare_generic(root, tmp_path / "out", "an na")
    # Alignments for some utterances only cannot share a data dir with the others.
    (root / "clip05.TextGrid").unlink()
    with pytest.raises(CorpusError, match="alignments for 7 of 8 utterances"):
        prepare_generic(root, tmp_path / "out", "anna")


def _grid_root(root: Path, ids: list[str]) -> None:
    for sub in ("video", "align"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for sid in ids:
        (root / "video" / f"{sid}.mp4").write_bytes(b"")
        words = words_from_id(sid)
        lines = ["0 1000 sil"] + [f"{1000 * (i + 1)} {1000 * (i + 2)} {w}" for i, w in enumerate(words)]
        (root / "align" / f"{sid}.align").write_text("\n".join(lines) + "\n")


def _grid_ids(n: int) -> list[str]:
    return [f"{c}{col}a{letter}{d}n" for c in "bl" for col in "bgrw" for letter in "abcdefgh" for d in "123"][:n]


def test_grid_speaker_without_a_list_gets_a_seeded_recorded_test_set(tmp_path):
    root = tmp_path / "grid/s2"
    _grid_root(root, _grid_ids(70))
    good, bad = prepare_grid(root, tmp_path / "a", "s2", None, 0.1, 0)
    chosen = (tmp_path / "a/test_ids.txt").read_text().split()
    assert len(chosen) == 50 and set(chosen) <= set(good) and not bad
    assert (tmp_path / "a/test.list").read_text().split() == chosen
    prepare_grid(root, tmp_path / "b", "s2", None, 0.1, 0)
    assert (tmp_path / "b/test_ids.txt").read_text().split() == chosen  # the same seed, the same choice
    with pytest.raises(FileNotFoundError, match="fewer than the 80 test ones"):
        prepare_grid(root, tmp_path / "c", "s2", None, 0.1, 0, num_test=80)


def test_grid_speaker_roots(tmp_path):
    flat = tmp_path / "flat"
    _grid_root(flat, _grid_ids(2))
    _grid_root(flat / "s3", _grid_ids(2))
    assert run(["local/grid/speaker_root.sh", str(flat), "s1"], ROOT).stdout.strip() == str(flat)
    assert run(["local/grid/speaker_root.sh", str(flat), "s3"], ROOT).stdout.strip() == str(flat / "s3")
    for speaker, message in (
        ("s2", f"GRID speaker s2 is not in {flat}: expected {flat}/s2/video and {flat}/s2/align"),
        ("anna", "'anna' is not a GRID speaker id"),
    ):
        proc = run(["local/grid/speaker_root.sh", str(flat), speaker], ROOT, check=False)
        assert proc.returncode != 0 and message in proc.stderr, proc.stderr


def _choose(recipe: Path, args: list[str], env: dict):
    return run(["local/corpus.sh", *args], recipe, env=env, check=False)


def test_corpus_choice_falls_back_only_when_nothing_was_set(recipe, tmp_path):
    env = {"GRID": "", "GRID_MIRROR": str(tmp_path / "no-mirror"), "GRID_DOWNLOAD": "false"}
    # Nothing set: the synthetic corpus, saying why, once the download failed (this machine has no
    # network to the corpus' site) or was not tried.
    for download in ("true", "false"):
        proc = _choose(recipe, ["auto", "data"], {**env, "GRID_DOWNLOAD": download})
        assert proc.returncode == 0 and proc.stdout.strip() == "synthetic"
        assert "falling back to the embedded synthetic corpus" in proc.stderr
        log = (recipe / "exp/log/grid_download.log").read_text()
        assert ("not downloading it (GRID_DOWNLOAD=false" in log) == (download == "false"), log
    # A mistyped GRID path is an error, never a run on another corpus; nothing is made there.
    typo = tmp_path / "gird"
    for corpus in ("auto", "grid"):
        proc = _choose(recipe, [corpus, "data"], {**env, "GRID": str(typo)})
        assert proc.returncode != 0 and f"GRID={typo} (db.sh or the environment) does not exist" in proc.stderr
        assert not typo.exists()
    # A speaker asked for that is not there is an error too.
    proc = _choose(recipe, ["--speaker", "s2", "auto", "data"], env)
    assert proc.returncode != 0 and "GRID speaker s2 is not in downloads/grid" in proc.stderr
    assert "falling back" not in proc.stderr
    # A generic corpus path that does not exist.
    proc = _choose(recipe, ["--corpus-dir", str(tmp_path / "anan"), "auto", "data"], env)
    assert proc.returncode != 0
    assert f"the corpus directory {tmp_path / 'anan'} (--corpus-dir) does not exist" in proc.stderr
    proc = _choose(recipe, ["generic", "data"], env)
    assert proc.returncode != 0 and "--corpus generic needs --corpus-dir" in proc.stderr


def test_grid_speaker_s2_without_its_data_fails_clearly(recipe, grid):
    """--speaker s2 where only s1 is to be had (the shared copy as the mirror): stage 0 names what
    it looked for, in auto and in grid mode, and prepares nothing."""
    env = {"GRID": "", "GRID_MIRROR": str(grid), "GRID_DOWNLOAD": "false"}
    for corpus in ("auto", "grid"):
        args = ["./run.sh", "--stop-stage", "0", "--corpus", corpus, "--speaker", "s2"]
        proc = run(args, recipe, env=env, check=False)
        assert proc.returncode != 0, proc.stdout[-2000:]
        assert "GRID speaker s2 is not in downloads/grid" in proc.stderr, proc.stderr[-2000:]
        assert not (recipe / "data/train").exists()

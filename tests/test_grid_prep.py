"""Stage 0 for GRID: id spelling, alignment files, splits, bad-input handling and the 95% rule."""

import re
import shutil
from pathlib import Path

import pytest
from conftest import ROOT, make_video, run

from vsynth.corpus.grid import GridError, check_align_words, read_align, split_ids, words_from_id
from vsynth.media import MediaError, probe_video, read_audio
from vsynth.utils.fileio import read_table


def write_align(path: Path, words, start=0):
    lines, t = [], start
    for w in ["sil", *words, "sil"]:
        lines.append(f"{t} {t + 5000} {w}\n")
        t += 5000
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(lines))


def test_words_from_id():
    assert words_from_id("bbaf2n") == ["bin", "blue", "at", "f", "two", "now"]
    assert words_from_id("swwz9a") == ["set", "white", "with", "z", "nine", "again"]
    with pytest.raises(GridError):
        words_from_id("bbaw2n")  # w is not a GRID letter
    with pytest.raises(GridError):
        words_from_id("bba")


def test_align_words_must_match_id(tmp_path):
    p = tmp_path / "bbaf2n.align"
    write_align(p, ["bin", "blue", "at", "f", "two", "now"])
    segs = read_align(p)
    assert segs[1].symbol == "bin" and segs[1].start == pytest.approx(0.2)
    assert check_align_words("bbaf2n", segs, p) == ["bin", "blue", "at", "f", "two", "now"]
    write_align(p, ["bin", "blue", "at", "f", "three", "now"])
    with pytest.raises(GridError, match=r"bbaf2n.align: words 'bin blue at f three now' disagree with the id bbaf2n"):
        check_align_words("bbaf2n", read_align(p), p)
    p.write_text("0 100 sil\n100 50 bin\n")
    with pytest.raises(GridError, match="ends before it starts"):
        read_align(p)


def test_split_is_deterministic():
    ids = [f"s1-{i:03d}" for i in range(900)]
    test = ids[::18]
    a = split_ids(ids, test, 0.1, seed=0)
    assert a == split_ids(list(reversed(ids)), test, 0.1, seed=0)
    assert (len(a["train"]), len(a["dev"]), len(a["test"])) == (765, 85, 50)
    assert not set(a["train"]) & set(a["dev"]) and not set(a["dev"]) & set(a["test"])
    assert split_ids(ids, test, 0.1, seed=1)["dev"] != a["dev"]


def test_committed_test_list():
    ids = (ROOT / "local/grid/test_ids/s1.txt").read_text().split()
    assert len(ids) == 50 == len(set(ids)) and ids == sorted(ids)
    for u in ids:
        assert u.startswith("s1-")
        words_from_id(u[3:])


def test_corrupt_truncated_and_silent_videos(tmp_path):
    good = make_video(tmp_path / "good.mp4")
    assert probe_video(good).num_frames == 25
    data = good.read_bytes()
    (tmp_path / "corrupt.mp4").write_bytes(b"\x00" * 64 + data[64:200])
    with pytest.raises(MediaError, match="corrupt.mp4: cannot decode video"):
        probe_video(tmp_path / "corrupt.mp4")
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    with pytest.raises(MediaError, match="cut.mp4"):
        probe_video(tmp_path / "cut.mp4")
    silent = make_video(tmp_path / "silent.mp4", with_audio=False)
    assert not probe_video(silent).has_audio
    with pytest.raises(MediaError, match="silent.mp4: no audio stream"):
        read_audio(silent)
    with pytest.raises(MediaError, match="nothere.mp4: file does not exist"):
        probe_video(tmp_path / "nothere.mp4")


def _fake_corpus(root: Path, num_good: int, bad: set[str]) -> list[str]:
    """A GRID-layout corpus of generated clips; ``bad`` picks which faults to plant."""
    ids = [f"bba{letter}{digit}n" for letter in "abcdefghij" for digit in "123456789"][: num_good + 4]
    for i, sid in enumerate(ids[:num_good]):
        make_video(root / "video" / f"{sid}.mp4", seconds=0.4, seed=i)
        write_align(root / "align" / f"{sid}.align", words_from_id(sid))
    faulty = ids[num_good:]
    if "truncated" in bad:
        sid = faulty[0]
        data = make_video(root / "video" / f"{sid}.mp4", seconds=0.4).read_bytes()
        (root / "video" / f"{sid}.mp4").write_bytes(data[: len(data) // 2])
        write_align(root / "align" / f"{sid}.align", words_from_id(sid))
    if "no_audio" in bad:
        sid = faulty[1]
        make_video(root / "video" / f"{sid}.mp4", seconds=0.4, with_audio=False)
        write_align(root / "align" / f"{sid}.align", words_from_id(sid))
    if "wrong_words" in bad:
        sid = faulty[2]
        make_video(root / "video" / f"{sid}.mp4", seconds=0.4)
        write_align(root / "align" / f"{sid}.align", words_from_id("lgwz9a"))
    if "missing_align" in bad:
        make_video(root / "video" / f"{faulty[3]}.mp4", seconds=0.4)
    return ids


def _prep(recipe: Path, root: Path, test_ids, nj=2, check=True):
    test_list = recipe / "test_ids.txt"
    content = "".join(f"s1-{t}\n" for t in test_ids)
    if not test_list.is_file() or test_list.read_text() != content:
        test_list.write_text(content)
    return run(
        ["local/grid/data_prep.sh", "--nj", str(nj), "--test-list", str(test_list), str(root), "data"],
        recipe,
        check=check,
    )


def test_data_prep_skips_one_bad_utterance_and_names_it(recipe, tmp_path):
    root = tmp_path / "grid"
    ids = _fake_corpus(root, 24, {"no_audio"})
    proc = _prep(recipe, root, ids[:3])
    assert f"s1-{ids[25]} did not come through: {root}/video/{ids[25]}.mp4: no audio stream" in proc.stderr
    assert "24 of 25 utterances came through (96.0%)" in proc.stdout
    n = {x: len(read_table(recipe / f"data/{x}/utt2spk")) for x in ("train", "dev", "test")}
    assert n == {"train": 19, "dev": 2, "test": 3}
    wavs = read_table(recipe / "data/train/wav.scp")
    assert all(Path(w).is_file() and Path(w).is_absolute() for _, w in wavs)
    text = dict(read_table(recipe / "data/test/text"))
    assert text[f"s1-{ids[0]}"] == " ".join(words_from_id(ids[0]))
    assert (recipe / "data/test/words.ctm").read_text().startswith(f"s1-{ids[0]} 1 0.000 0.200 sil\n")
    # A rerun does nothing and says so.
    again = _prep(recipe, root, ids[:3])
    assert "up to date" in again.stdout and "extracting" not in again.stdout


def test_data_prep_fails_under_95_percent_and_names_each(recipe, tmp_path):
    root = tmp_path / "grid"
    ids = _fake_corpus(root, 20, {"truncated", "no_audio", "wrong_words", "missing_align"})
    proc = _prep(recipe, root, ids[:2], check=False)
    assert proc.returncode != 0
    err = proc.stderr
    assert "20 of 24 utterances came through (83.3%)" in proc.stdout
    assert "fewer than 95% of the utterances came through" in err
    assert f"s1-{ids[20]} did not come through: {root}/video/{ids[20]}.mp4" in err  # truncated
    assert f"s1-{ids[21]} did not come through: {root}/video/{ids[21]}.mp4: no audio stream" in err
    assert f"s1-{ids[22]} did not come through: {root}/align/{ids[22]}.align: words" in err
    assert f"s1-{ids[23]} did not come through: missing file {root}/align/{ids[23]}.align" in err
    assert not (recipe / "data/train").exists()  # nothing half-written is left as a result


def test_data_prep_on_real_grid_subset(recipe, tmp_path, grid):
    root = tmp_path / "grid"
    (root / "video").mkdir(parents=True)
    (root / "align").mkdir()
    ids = sorted(p.stem for p in (grid / "video").glob("*.mp4"))[:12]
    for sid in ids:
        (root / "video" / f"{sid}.mp4").symlink_to(grid / "video" / f"{sid}.mp4")
        shutil.copyfile(grid / "align" / f"{sid}.align", root / "align" / f"{sid}.align")
    _prep(recipe, root, ids[:2])
    wav = read_table(recipe / "data/test/wav.scp")[0][1]
    import wave

    with wave.open(wav) as w:
        assert (w.getnchannels(), w.getframerate(), w.getsampwidth()) == (1, 16000, 2)
        assert 2.9 < w.getnframes() / 16000 < 3.1


BOOKKEEPING = (  # per-run names and the stamps' records, not data
    r"(wav|bad_utts\.extract)\.\d+|num_jobs$|cmdline$|\.lock$|\.done(\.info)?$|\.producers(\.lock)?$|\.dropped$"
)


def test_data_prep_same_bytes_for_any_nj(recipe, tmp_path):
    root = tmp_path / "grid"
    ids = _fake_corpus(root, 9, set())
    test_list = recipe / "test_ids.txt"
    test_list.write_text(f"s1-{ids[0]}\n")
    outputs = {}
    for nj in (1, 3):
        run(["local/grid/data_prep.sh", "--nj", str(nj), "--test-list", str(test_list), str(root), f"data{nj}"], recipe)
        outputs[nj] = {
            str(p.relative_to(recipe / f"data{nj}")): p.read_bytes().replace(f"/data{nj}/".encode(), b"/data/")
            for p in sorted((recipe / f"data{nj}").rglob("*"))
            if p.is_file()
            and "split" not in str(p)
            and "/log/" not in str(p)
            and not re.match(BOOKKEEPING, p.name)
        }
    assert outputs[1] == outputs[3]
    assert sum(k.endswith(".wav") for k in outputs[1]) == 9
    assert {"train/wav.scp", "dev/wav.scp", "test/wav.scp", "train/words.ctm", "local/grid/all/text"} <= set(outputs[1])


def test_frame_rate_of_grid_clips(grid):
    # The shared copies stamp every frame at time 0; the nominal rate must win over the average.
    from vsynth.media import probe_video, video_frame_rate

    clip = sorted((grid / "video").glob("*.mp4"))[0]
    assert video_frame_rate(clip) == 25.0
    assert probe_video(clip, decode=False).frame_rate == 25.0


def test_data_prep_fails_when_the_test_set_comes_out_smaller_than_its_list(recipe, tmp_path):
    """One bad clip among 25 passes the 95% rule, but not when it is a test utterance: the test set
    would be smaller than asked for, and scores would be over other sentences."""
    root = tmp_path / "grid"
    ids = _fake_corpus(root, 24, {"no_audio"})
    proc = _prep(recipe, root, ids[:2] + [ids[25]], check=False)  # ids[25]: the clip without audio
    assert proc.returncode != 0
    assert "(test set): 2 of 3 utterances came through" in proc.stdout
    assert f"s1-{ids[25]} did not come through: {root}/video/{ids[25]}.mp4: no audio stream" in proc.stderr
    assert not (recipe / "data/train").exists()

"""Data-dir validation, repair, splitting and filtering, through the library and the utils/ scripts."""

from pathlib import Path

import pytest
from conftest import ROOT, run

from vsynth.data.datadir import filter_lines, fix_data_dir, split_data_dir, subset_data_dir, validate_data_dir
from vsynth.utils.fileio import read_table


def make_data_dir(d: Path, utts=("s1-a", "s1-b", "s1-c", "s1-d"), with_ctm=True) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    media = d / "media"
    media.mkdir(exist_ok=True)
    for u in utts:
        (media / f"{u}.mp4").write_bytes(b"x")
    (d / "video.scp").write_text("".join(f"{u} {media / (u + '.mp4')}\n" for u in utts))
    (d / "text").write_text("".join(f"{u} bin blue\n" for u in utts))
    (d / "utt2spk").write_text("".join(f"{u} s1\n" for u in utts))
    (d / "spk2utt").write_text("s1 " + " ".join(utts) + "\n")
    (d / "utt2num_frames").write_text("".join(f"{u} 300\n" for u in utts))
    (d / "frame_rate").write_text("100\n")
    if with_ctm:
        (d / "phones.ctm").write_text(
            "".join(f"{u} 1 0.00 0.50 sil\n{u} 1 0.50 0.10 b\n{u} 1 0.60 0.40 sil\n" for u in utts)
        )
    return d


def errors_of(d: Path) -> str:
    report = validate_data_dir(d)
    assert not report.ok
    return "\n".join(report.errors)


def test_valid_dir_passes(tmp_path):
    d = make_data_dir(tmp_path / "data")
    report = validate_data_dir(d)
    assert report.ok, report.errors
    proc = run([str(ROOT / "utils/validate_data_dir.sh"), str(d)], tmp_path)
    assert "successfully validated" in proc.stdout


def test_unsorted_scp_is_rejected(tmp_path):
    d = make_data_dir(tmp_path / "data")
    lines = (d / "video.scp").read_text().splitlines(True)
    (d / "video.scp").write_text(lines[1] + lines[0] + "".join(lines[2:]))
    msg = errors_of(d)
    assert "video.scp: not sorted in C order at line 2" in msg and "'s1-b' before 's1-a'" in msg
    proc = run([str(ROOT / "utils/validate_data_dir.sh"), str(d)], tmp_path, check=False)
    assert proc.returncode == 1 and "not sorted" in proc.stderr


def test_duplicated_scp_is_rejected(tmp_path):
    d = make_data_dir(tmp_path / "data")
    lines = (d / "video.scp").read_text().splitlines(True)
    (d / "video.scp").write_text(lines[0] + lines[0] + "".join(lines[1:]))
    assert "video.scp: duplicate key 's1-a' (line 2)" in errors_of(d)


def test_cross_file_inconsistency(tmp_path):
    d = make_data_dir(tmp_path / "data")
    (d / "text").write_text("s1-a bin\ns1-b bin\ns1-c bin\n")
    assert "text: 1 utterance(s) of utt2spk missing, e.g. s1-d" in errors_of(d)
    d = make_data_dir(tmp_path / "data2")
    (d / "spk2utt").write_text("s1 s1-a s1-b\n")
    assert "spk2utt does not agree with utt2spk" in errors_of(d)
    d = make_data_dir(tmp_path / "data3")
    (d / "utt2spk").write_text("s1-a s1\ns1-b s1\ns1-c s2\ns1-d s1\n")
    (d / "spk2utt").write_text("s1 s1-a s1-b s1-d\ns2 s1-c\n")
    assert "utterance id s1-c does not start with its speaker id s2" in errors_of(d)


def test_paths_pipes_and_missing_files(tmp_path):
    d = make_data_dir(tmp_path / "data")
    (d / "media" / "s1-c.mp4").unlink()
    assert f"video.scp: utterance s1-c: file {d / 'media' / 's1-c.mp4'} does not exist" in errors_of(d)
    assert validate_data_dir(d, check_files=False).ok
    d = make_data_dir(tmp_path / "data2")
    (d / "wav.scp").write_text("".join(f"s1-{x} sox a.wav -t wav - |\n" for x in "abcd"))
    assert "pipes are not allowed" in errors_of(d)
    d = make_data_dir(tmp_path / "data3")
    (d / "wav.scp").write_text("".join(f"s1-{x} rel/{x}.wav\n" for x in "abcd"))
    assert "is not absolute" in errors_of(d)


def test_frame_rate_num_frames_and_ctm_checks(tmp_path):
    d = make_data_dir(tmp_path / "data")
    (d / "frame_rate").write_text("0\n")
    assert "frame_rate: expected one positive number" in errors_of(d)
    d = make_data_dir(tmp_path / "data2")
    (d / "utt2num_frames").write_text("s1-a 300\ns1-b -3\ns1-c 300\ns1-d 300\n")
    assert "utt2num_frames: utterance s1-b: '-3' is not a positive integer" in errors_of(d)
    d = make_data_dir(tmp_path / "data3")
    (d / "phones.ctm").write_text((d / "phones.ctm").read_text().replace("s1-b 1 0.50 0.10 b", "s1-b 1 0.40 0.10 b"))
    assert "utterance s1-b: segment 'b' at 0.400s overlaps" in errors_of(d)
    d = make_data_dir(tmp_path / "data4")
    (d / "phones.ctm").write_text((d / "phones.ctm").read_text().replace("0.10 b", "0.10 q"))
    assert "symbol 'q' is not in the 41-phone set" in errors_of(d)
    d = make_data_dir(tmp_path / "data5")
    (d / "phones.ctm").write_text(
        "".join(line for line in (d / "phones.ctm").read_text().splitlines(True) if not line.startswith("s1-d"))
    )
    assert "phones.ctm: 1 utterance(s) of utt2spk have no segments, e.g. s1-d" in errors_of(d)


def test_fix_keeps_intersection_and_sorts(tmp_path):
    d = make_data_dir(tmp_path / "data")
    (d / "text").write_text("s1-d bin\ns1-a bin\ns1-b bin\n")  # unsorted, s1-c missing
    (d / "phones.ctm").write_text(
        "".join(line for line in (d / "phones.ctm").read_text().splitlines(True) if not line.startswith("s1-a"))
    )
    kept, removed = fix_data_dir(d)
    assert (kept, removed) == (2, 2)
    assert [k for k, _ in read_table(d / "video.scp")] == ["s1-b", "s1-d"]
    assert (d / "spk2utt").read_text() == "s1 s1-b s1-d\n"
    assert validate_data_dir(d).ok
    assert (d / ".backup" / "text").read_text().startswith("s1-d")


def test_split_is_contiguous_and_complete(tmp_path):
    utts = tuple(f"s1-u{i:02d}" for i in range(10))
    d = make_data_dir(tmp_path / "data", utts)
    run([str(ROOT / "utils/split_data.sh"), str(d), "3"], tmp_path)
    parts = [[k for k, _ in read_table(d / "split3" / str(j) / "utt2spk")] for j in (1, 2, 3)]
    assert sum(parts, []) == list(utts)
    assert [len(p) for p in parts] == [3, 3, 4]
    for j, p in enumerate(parts, 1):
        sub = d / "split3" / str(j)
        assert validate_data_dir(sub).ok
        assert {line.split()[0] for line in (sub / "phones.ctm").read_text().splitlines()} == set(p)
    with pytest.raises(ValueError, match="cannot split 10 utterances into 11"):
        split_data_dir(d, 11)


def test_filter_subset_and_spk2utt_tools(tmp_path):
    d = make_data_dir(tmp_path / "data")
    ids = tmp_path / "ids"
    ids.write_text("s1-b\ns1-d extra fields\n")
    out = run([str(ROOT / "utils/filter_scp.sh"), str(ids), str(d / "text")], tmp_path).stdout
    assert out == "s1-b bin blue\ns1-d bin blue\n"
    out = run([str(ROOT / "utils/filter_scp.sh"), "--exclude", str(ids), str(d / "text")], tmp_path).stdout
    assert out == "s1-a bin blue\ns1-c bin blue\n"
    assert filter_lines(["x"], ["x 1\n", "y 2\n"]) == ["x 1\n"]
    assert subset_data_dir(d, tmp_path / "sub", {"s1-a", "s1-c"}) == 2
    assert validate_data_dir(tmp_path / "sub").ok
    out = run(f"printf 's2-x s2\\ns1-b s1\\ns1-a s1\\n' | {ROOT}/utils/utt2spk_to_spk2utt.sh", tmp_path).stdout
    assert out == "s1 s1-a s1-b\ns2 s2-x s2\n".replace(" s2\n", "\n")

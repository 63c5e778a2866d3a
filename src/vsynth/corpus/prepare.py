"""Scan a GRID-layout corpus into an ``all`` data dir plus train/dev/test id lists."""

from __future__ import annotations

import os
import random
from pathlib import Path

from vsynth.corpus.grid import GridError, check_align_words, find_videos, read_align, split_ids
from vsynth.data.ctm import write_ctm
from vsynth.data.datadir import utt2spk_to_spk2utt
from vsynth.utils.fileio import atomic_write, write_table


def prepare_grid(
    root: str | os.PathLike,
    out_dir: str | os.PathLike,
    speaker: str,
    test_ids: list[str] | None,
    dev_fraction: float,
    seed: int,
    num_test: int = 50,
) -> tuple[list[str], list[tuple[str, str]]]:
    """Write ``<out>/all/{video.scp,text,utt2spk,spk2utt,words.ctm}``, ``<out>/{train,dev,test}.list``
    and ``<out>/candidates.list``. Returns (good utterance ids, [(utt, reason) for bad ones]).

    Without ``test_ids`` (a speaker with no shipped list), the test set is a seeded choice of
    ``num_test`` of the usable utterances, written to ``<out>/test_ids.txt`` for the record."""
    root, out = Path(root).resolve(), Path(out_dir)
    if not (root / "video").is_dir():
        raise FileNotFoundError(f"{root}: expected a GRID corpus with a video/ directory")
    if not (root / "align").is_dir():
        raise FileNotFoundError(f"{root}: expected a GRID corpus with an align/ directory")
    videos = find_videos(root)
    aligns = {p.stem: p for p in sorted((root / "align").glob("*.align"))}
    candidates = sorted(set(videos) | set(aligns))
    bad: list[tuple[str, str]] = []
    video_scp, text, utt2spk, words_ctm = [], [], {}, {}
    for sid in candidates:
        utt = f"{speaker}-{sid}"
        if sid not in aligns:
            bad.append((utt, f"missing file {root}/align/{sid}.align for video {videos[sid]}"))
            continue
        if sid not in videos:
            bad.append((utt, f"missing video for alignment {aligns[sid]} (expected {root}/video/{sid}.mp4)"))
            continue
        try:
            segments = read_align(aligns[sid])
            words = check_align_words(sid, segments, aligns[sid])
        except (GridError, UnicodeDecodeError) as e:
            bad.append((utt, str(e)))
            continue
        video_scp.append((utt, str(videos[sid])))
        text.append((utt, " ".join(words)))
        utt2spk[utt] = speaker
        words_ctm[utt] = segments
    all_dir = out / "all"
    write_table(all_dir / "video.scp", video_scp)
    write_table(all_dir / "text", text)
    write_table(all_dir / "utt2spk", utt2spk.items())
    write_table(all_dir / "spk2utt", utt2spk_to_spk2utt(utt2spk))
    write_ctm(all_dir / "words.ctm", words_ctm, decimals=3)
    all_utts = [f"{speaker}-{sid}" for sid in candidates]
    if test_ids is None:
        usable = sorted(utt2spk)
        if len(usable) < num_test:
            raise FileNotFoundError(
                f"{root}: {len(usable)} usable utterances, fewer than the {num_test} test ones asked for"
            )
        test_ids = sorted(random.Random(seed).sample(usable, num_test))
        with atomic_write(out / "test_ids.txt") as f:
            f.writelines(f"{u}\n" for u in test_ids)
    missing_test = sorted(set(test_ids) - set(all_utts))
    if missing_test:
        bad.extend((u, "listed in the test list but absent from the corpus") for u in missing_test)
    splits = split_ids(all_utts, test_ids, dev_fraction, seed)
    for name, ids in list(splits.items()) + [("candidates", sorted(set(all_utts) | set(test_ids)))]:
        with atomic_write(out / f"{name}.list") as f:
            f.writelines(f"{u}\n" for u in ids)
    with atomic_write(out / "bad_utts.prep") as f:
        f.writelines(f"{u} {reason}\n" for u, reason in bad)
    return sorted(utt2spk), bad

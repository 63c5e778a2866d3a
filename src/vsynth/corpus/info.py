"""What stage 0 prepared, for every report to name: ``data/corpus.json`` holds the corpus, the
speaker, its root, the split protocol and the video format."""

from __future__ import annotations

import json
import os
from pathlib import Path

NAMES = {
    "grid": "GRID (Cooke et al. 2006)",
    "synthetic": "the embedded synthetic corpus (local/synthetic)",
    "generic": "a corpus in the generic layout (local/generic)",
}
DEFAULT = "data/corpus.json"  # where stage 0 writes it, in the recipe dir


def corpus_info(corpus: str, data: str | os.PathLike) -> dict:
    """The record of the corpus prepared in ``data`` (data/{train,dev,test} and data/local/<corpus>)."""
    from vsynth.media import probe_video
    from vsynth.utils.fileio import read_table

    data = Path(data)
    local = data / "local" / corpus
    # a test-only set (new clips scored with trained models) has no train or dev dir
    utt2spk = {x: read_table(data / x / "utt2spk") if (data / x).is_dir() else [] for x in ("train", "dev", "test")}
    first_set = next(x for x in ("train", "dev", "test") if utt2spk[x])
    speakers = sorted({spk for rows in utt2spk.values() for _, spk in rows})
    counts = {x: len(rows) for x, rows in utt2spk.items()}
    first = read_table(data / first_set / "video.scp")[0][1]
    video = probe_video(first, decode=False)
    split = (local / "split").read_text(encoding="utf-8").strip() if (local / "split").is_file() else ""
    if corpus == "synthetic" and not split:
        split = "the generator's own test/dev/train split (conf/synthetic.yaml)"
    return {
        "corpus": corpus,
        "name": NAMES.get(corpus, corpus),
        "speaker": " ".join(speakers),
        "root": (local / "corpus_root").read_text(encoding="utf-8").strip()
        if (local / "corpus_root").is_file()
        else "",
        "split": split,
        "utterances": counts,
        "video": {"frame_rate": round(video.frame_rate, 3), "width": video.width, "height": video.height},
        "audio": (data / first_set / "wav.scp").is_file(),
        "phone_timings": "shipped with the corpus"
        if (data / first_set / "phone_timings").is_file() or not (data / first_set / "wav.scp").is_file()
        else "forced alignment of the audio (stage 1)",
    }


def describe(info: dict) -> str:
    """One line naming the corpus, speaker and protocol."""
    v = info["video"]
    n = info["utterances"]
    return (
        f"Corpus: {info['name']}, speaker {info['speaker']}"
        + (f" ({info['root']})" if info.get("root") else "")
        + f"; {v['frame_rate']:g} fps {v['width']}x{v['height']} video"
        + f"; train/dev/test {n['train']}/{n['dev']}/{n['test']}"
        + (f"; split: {info['split']}" if info.get("split") else "")
        + f"; phone timings: {info['phone_timings']}."
    )


def load(path: str | os.PathLike = DEFAULT) -> dict | None:
    """``data/corpus.json`` where stage 0 wrote it (None where there is none)."""
    path = Path(path)
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def header_lines(path: str | os.PathLike = DEFAULT, scored: list[str] | None = None) -> list[str]:
    """The lines a report opens with under its title (the corpus line and a blank line), or none
    where stage 0 left no record. ``scored``: a report on sets other than the recipe's own split
    (new clips scored by trained models) names them, one description each (e.g. "new: 85
    utterances, exp/labels_ph/new"), and the corpus line then says what the models were trained on."""
    info = load(path)
    if not scored:
        return [describe(info), ""] if info else []
    lines = [f"Models trained on: {describe(info)}", ""] if info else []
    return lines + [f"Scored here: {'; '.join(scored)}.", ""]

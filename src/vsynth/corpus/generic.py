"""The generic corpus layout: a folder of videos of one speaker, each with its transcript and,
optionally, word or phone alignments.

::

    <root>/<id>.mp4         the video with its audio (also .mov .avi .mkv .mpg .mpeg .webm);
                            any frame rate, any resolution
    <root>/<id>.txt         the transcript: the words spoken, in one or more lines of plain text
                            (numbers, capitals and punctuation are normalised as stage 10 does)
    <root>/<id>.TextGrid    optional: a Praat TextGrid with a "words" and/or a "phones" interval
                            tier (names case-insensitive; "word"/"phone" too); empty intervals
                            are silence
    <root>/words.ctm        optional: ``<id> 1 <start> <dur> <word>`` lines for every file id
    <root>/phones.ctm       optional: the same for phones (ARPAbet, stress digits allowed)
    <root>/lexicon.txt      optional: ``<word> <phone> ...`` for words outside CMUdict

Phone timings shipped with words are used as they are (stage 1 then skips the corpus); without
them stage 1 aligns the audio to the transcript. The split is the given test/dev lists (file ids
or utterance ids, one per line) or a seeded fraction of the utterances.
"""

from __future__ import annotations

import os
import random
import re
from dataclasses import dataclass
from pathlib import Path

from vsynth.data.ctm import CtmError, Segment, read_ctm, write_ctm
from vsynth.data.datadir import utt2spk_to_spk2utt
from vsynth.phones import PHONE_TO_ID, SHORT_PAUSE, SILENCE, normalise_phone
from vsynth.utils.fileio import atomic_write, write_table

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".mpg", ".mpeg", ".webm")
SAFE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
WORD_TIERS = ("words", "word")
PHONE_TIERS = ("phones", "phone")
SILENT_LABELS = ("", "sil", "sp", "spn", "<sil>", "#", "_", "pau", "silence")


class CorpusError(ValueError):
    """A file of the corpus that cannot be used; the message names it."""


@dataclass
class Item:
    """One file id of the corpus: its video, transcript and alignment files (None where absent)."""

    fid: str
    video: Path | None = None
    text: Path | None = None
    textgrid: Path | None = None


def scan(root: str | os.PathLike) -> dict[str, Item]:
    """The file ids of ``root`` with their files. Two videos of one id are an error."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: the corpus directory does not exist")
    items: dict[str, Item] = {}
    for path in sorted(root.iterdir()):
        if path.name.startswith(".") or not path.is_file():
            continue
        suffix = path.suffix.lower()
        item = items.setdefault(path.stem, Item(path.stem))
        if suffix in VIDEO_SUFFIXES:
            if item.video is not None:
                raise CorpusError(f"{root}: two videos for id {path.stem}: {item.video.name} and {path.name}")
            item.video = path
        elif suffix == ".txt":
            item.text = path
        elif suffix == ".textgrid":
            item.textgrid = path
    return {k: v for k, v in items.items() if v.video or v.text or v.textgrid}


def read_transcript(path: Path) -> list[str]:
    """The words of a transcript file, normalised (lower case, numbers spelt out, no punctuation)."""
    from vsynth.text.normalise import TextError, normalise

    try:
        raw = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise CorpusError(f"{path}: not UTF-8 text ({e})") from None
    raw = " ".join(raw.split())
    if not raw:
        raise CorpusError(f"{path}: empty transcript")
    try:
        words = normalise(path.stem, raw).words
    except TextError as e:
        raise CorpusError(f"{path}: {e}") from None
    if not words:
        raise CorpusError(f"{path}: no words in '{raw}'")
    return words


def _silence(label: str, first: bool, last: bool) -> str | None:
    """The 41-set silence symbol of an empty or silent label (None for a spoken one)."""
    if label.strip().lower() in SILENT_LABELS:
        return SILENCE if first or last else SHORT_PAUSE
    return None


def _tier_segments(entries, path: Path, tier: str, phones: bool) -> list[Segment]:
    """A TextGrid tier's intervals as segments: silent ones as sil (at the ends) or sp, phones
    in the 41-symbol set, words in lower case."""
    out: list[Segment] = []
    entries = [e for e in entries if e.end > e.start]
    for i, e in enumerate(entries):
        sil = _silence(e.label, i == 0, i == len(entries) - 1)
        if sil is not None:
            symbol = sil
        elif phones:
            try:
                symbol = normalise_phone(e.label)
            except ValueError as err:
                raise CorpusError(f"{path}: tier '{tier}' at {e.start:.3f} s: {err}") from None
        else:
            symbol = e.label.strip().lower()
            if len(symbol.split()) != 1:
                raise CorpusError(f"{path}: tier '{tier}' at {e.start:.3f} s: '{e.label}' is not one word")
        if out and out[-1].symbol == symbol and symbol in (SILENCE, SHORT_PAUSE):
            out[-1] = Segment(out[-1].start, e.end, symbol)  # merge adjacent silences
        elif out and e.start > out[-1].end + 1e-6:  # a gap between intervals is a pause
            out.append(Segment(out[-1].end, e.start, SHORT_PAUSE))
            out.append(Segment(e.start, e.end, symbol))
        else:
            out.append(Segment(e.start, e.end, symbol))
    if not out:
        raise CorpusError(f"{path}: tier '{tier}' has no intervals")
    return out


def read_textgrid(path: Path) -> tuple[list[Segment] | None, list[Segment] | None]:
    """(word segments, phone segments) of a Praat TextGrid, each None where its tier is absent."""
    from praatio import textgrid

    try:
        tg = textgrid.openTextgrid(str(path), includeEmptyIntervals=True)
    except Exception as e:  # praatio raises several types for malformed files
        raise CorpusError(f"{path}: not a readable TextGrid ({type(e).__name__}: {e})") from None
    names = {name.lower(): name for name in tg.tierNames}
    found: dict[str, list[Segment]] = {}
    for kind, candidates in (("words", WORD_TIERS), ("phones", PHONE_TIERS)):
        for c in candidates:
            if c in names:
                tier = tg.getTier(names[c])
                if not isinstance(tier, textgrid.IntervalTier):
                    raise CorpusError(f"{path}: tier '{names[c]}' is not an interval tier")
                found[kind] = _tier_segments(tier.entries, path, names[c], kind == "phones")
                break
    if not found:
        raise CorpusError(f"{path}: no 'words' or 'phones' interval tier (tiers: {', '.join(tg.tierNames)})")
    return found.get("words"), found.get("phones")


def _check_words(fid: str, words: list[str], segments: list[Segment], where: str) -> None:
    spoken = [s.symbol for s in segments if s.symbol not in (SILENCE, SHORT_PAUSE)]
    if spoken != words:
        raise CorpusError(
            f"{where}: words '{' '.join(spoken)}' disagree with the transcript of {fid} ('{' '.join(words)}')"
        )


def _check_phones(segments: list[Segment], where: str) -> None:
    if not any(s.symbol in PHONE_TO_ID and s.symbol not in (SILENCE, SHORT_PAUSE) for s in segments):
        raise CorpusError(f"{where}: no spoken phone")


def _read_list(path: str | os.PathLike, speaker: str) -> list[str]:
    with open(path, encoding="utf-8") as f:
        ids = [line.split()[0] for line in f if line.strip()]
    return sorted({u if u.startswith(f"{speaker}-") else f"{speaker}-{u}" for u in ids})


def split_fraction(utts: list[str], test_fraction: float, dev_fraction: float, seed: int) -> dict[str, list[str]]:
    """A seeded split: ``round(test_fraction * N)`` test and ``round(dev_fraction * N)`` dev
    utterances drawn from the sorted ids, the rest for training."""
    utts = sorted(utts)
    rng = random.Random(seed)
    num_test = round(test_fraction * len(utts))
    test = sorted(rng.sample(utts, num_test))
    rest = sorted(set(utts) - set(test))
    dev = sorted(rng.sample(rest, min(round(dev_fraction * len(utts)), len(rest))))
    return {"train": sorted(set(rest) - set(dev)), "dev": dev, "test": test}


def prepare_generic(
    root: str | os.PathLike,
    out_dir: str | os.PathLike,
    speaker: str,
    test_list: str | None = None,
    dev_list: str | None = None,
    test_fraction: float = 0.1,
    dev_fraction: float = 0.1,
    seed: int = 0,
) -> tuple[list[str], list[tuple[str, str]], dict]:
    """Write ``<out>/all/{video.scp,text,utt2spk,spk2utt[,words.ctm][,phones.ctm]}``,
    ``<out>/{train,dev,test,candidates}.list`` and ``<out>/bad_utts.prep``. Returns (good
    utterance ids, [(utt, reason)], a summary of the split and alignments)."""
    if not SAFE_ID.match(speaker):
        raise CorpusError(f"speaker id '{speaker}' must be letters, digits and _.+- (no spaces)")
    root, out = Path(root).resolve(), Path(out_dir)
    items = scan(root)
    if not any(i.video for i in items.values()):
        raise FileNotFoundError(f"{root}: no video ({', '.join(VIDEO_SUFFIXES)}) in the corpus directory")
    ctms: dict[str, dict[str, list[Segment]]] = {}
    for kind in ("words", "phones"):
        if (root / f"{kind}.ctm").is_file():
            try:
                ctms[kind] = read_ctm(root / f"{kind}.ctm")
            except CtmError as e:
                raise CorpusError(str(e)) from None
    bad: list[tuple[str, str]] = []
    video_scp, text, utt2spk = [], [], {}
    aligned: dict[str, dict[str, list[Segment]]] = {"words": {}, "phones": {}}
    for fid, item in sorted(items.items()):
        utt = f"{speaker}-{fid}"
        if not SAFE_ID.match(fid):
            bad.append((utt, f"file id '{fid}' has characters other than letters, digits and _.+-"))
            continue
        if item.video is None:
            bad.append((utt, f"no video for {item.text or item.textgrid}"))
            continue
        if item.text is None:
            bad.append((utt, f"missing transcript {root}/{fid}.txt for video {item.video}"))
            continue
        try:
            words = read_transcript(item.text)
            segs: dict[str, list[Segment] | None] = {"words": None, "phones": None}
            if item.textgrid is not None:
                segs["words"], segs["phones"] = read_textgrid(item.textgrid)
            for kind, ctm in ctms.items():
                if segs[kind] is None and fid in ctm:
                    segs[kind] = [
                        Segment(s.start, s.end, normalise_phone(s.symbol) if kind == "phones" else s.symbol.lower())
                        for s in ctm[fid]
                    ]
            if segs["words"] is not None:
                _check_words(fid, words, segs["words"], str(item.textgrid or root / "words.ctm"))
            if segs["phones"] is not None:
                _check_phones(segs["phones"], str(item.textgrid or root / "phones.ctm"))
                if segs["words"] is None:
                    raise CorpusError(f"{item.textgrid or root / 'phones.ctm'}: phone timings without word timings")
        except (CorpusError, ValueError) as e:
            bad.append((utt, str(e)))
            continue
        video_scp.append((utt, str(item.video)))
        text.append((utt, " ".join(words)))
        utt2spk[utt] = speaker
        for kind in ("words", "phones"):
            if segs[kind] is not None:
                aligned[kind][utt] = segs[kind]
    all_dir = out / "all"
    write_table(all_dir / "video.scp", video_scp)
    write_table(all_dir / "text", text)
    write_table(all_dir / "utt2spk", utt2spk.items())
    write_table(all_dir / "spk2utt", utt2spk_to_spk2utt(utt2spk))
    good = sorted(utt2spk)
    summary: dict = {"alignments": {}}
    for kind in ("words", "phones"):
        have = aligned[kind]
        (all_dir / f"{kind}.ctm").unlink(missing_ok=True)
        if not have:
            summary["alignments"][kind] = "none"
            continue
        missing = [u for u in good if u not in have]
        if missing:  # an alignment for some utterances only: the rest cannot share the data dir's ctm
            raise CorpusError(
                f"{root}: {kind} alignments for {len(have)} of {len(good)} utterances; "
                f"missing for e.g. {', '.join(missing[:5])} (ship them for every utterance or for none)"
            )
        write_ctm(all_dir / f"{kind}.ctm", have, decimals=3)
        summary["alignments"][kind] = "TextGrid" if any(i.textgrid for i in items.values()) else f"{kind}.ctm"
    candidates = sorted(f"{speaker}-{fid}" for fid in items)
    if test_list:
        test = _read_list(test_list, speaker)
        unknown = sorted(set(test) - set(candidates))
        if unknown:
            raise CorpusError(f"{test_list}: {len(unknown)} test ids are not in {root}, e.g. {', '.join(unknown[:5])}")
        rest = sorted(set(good) - set(test))
        if dev_list:
            dev = _read_list(dev_list, speaker)
            clash = sorted(set(dev) & set(test))
            if clash:
                raise CorpusError(
                    f"{dev_list}: {len(clash)} ids are also in the test list {test_list}, e.g. {clash[0]}"
                )
        else:
            dev = sorted(random.Random(seed).sample(rest, round(dev_fraction * len(rest))))
        splits = {"train": sorted(set(rest) - set(dev)), "dev": sorted(set(dev) & set(good)), "test": test}
        summary["split"] = {
            "test": f"list {test_list}",
            "dev": f"list {dev_list}" if dev_list else f"{dev_fraction:g} of the rest, seed {seed}",
        }
    else:
        if dev_list:
            raise CorpusError("a dev list needs a test list too")
        splits = split_fraction(good, test_fraction, dev_fraction, seed)
        summary["split"] = {
            "test": f"{test_fraction:g} of the utterances, seed {seed}",
            "dev": f"{dev_fraction:g}, seed {seed}",
        }
    summary["asked"] = {k: len(v) for k, v in splits.items()}
    for name, ids in list(splits.items()) + [("candidates", sorted(set(candidates) | set(splits["test"])))]:
        with atomic_write(out / f"{name}.list") as f:
            f.writelines(f"{u}\n" for u in ids)
    with atomic_write(out / "bad_utts.prep") as f:
        f.writelines(f"{u} {reason}\n" for u, reason in bad)
    return good, bad, summary

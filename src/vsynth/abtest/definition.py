"""A viewing test's definition (``test.json``): its mode, the systems, and for every test sentence
each stimulus video, named by a path relative to the definition, its SHA-256 and its duration. A
vote stores the hashes of the videos it was cast on, so it always refers to exactly the videos that
were shown; the server refuses a definition whose files no longer match.

Modes:

- ``ab``: pairs of systems side by side, the viewer picks one (the seed's test); ``pairs``;
- ``mos``: absolute category rating with a hidden reference (ITU-T P.910/P.913 ACR-HR): each
  stimulus alone, rated 1-5, the real recording (``reference``) among them;
- ``intelligibility``: speech in noise under a face: stimuli ``<condition>@<snr>`` for each
  condition (the systems, the real face ``reference`` and ``audio`` alone: a still face) and SNR in
  dB, plus ``reference@clean`` (no noise) for the attention check; each sentence's GRID
  ``keywords`` (the letter and the digit) are the answers.

Layout (version 2; version 1 is an ``ab`` test whose durations are read from its videos)::

    {"version": 2, "mode": "ab", "name": "...", "seed": 0, "systems": ["PHDV", "HSMM"],
     "pairs": [["PHDV", "HSMM"]], "reference": "reference" | null,
     "conditions": [], "snrs": [], "noise": null,
     "sentences": [{"utt": "s1-bbaz6p", "text": "bin blue at z six please", "keywords": null,
                    "videos": {"PHDV": {"path": "video/PHDV/s1-bbaz6p.mp4", "sha256": "...",
                                        "duration": 3.0}, ...}}]}

``reference`` names the entry of ``videos`` that holds the real recording; it is not one of
``systems``.
"""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from vsynth.utils.fileio import sha256_file

VERSION = 2
REFERENCE = "reference"
AUDIO = "audio"  # the intelligibility test's audio-alone condition (a still face)
CLEAN = "clean"  # the intelligibility test's SNR label of the noiseless attention check
MODES = ("ab", "mos", "intelligibility")
# GRID's grammar: command colour preposition LETTER DIGIT adverb; the letters leave out w
GRID_LETTERS = tuple("abcdefghijklmnopqrstuvxyz")
GRID_DIGITS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")


@dataclass
class Video:
    path: Path  # absolute
    sha256: str
    duration: float | None = None  # seconds


@dataclass
class Sentence:
    utt: str
    text: str
    videos: dict[str, Video]
    keywords: dict[str, str] | None = None  # intelligibility: {"letter": "z", "digit": "6"}


def stimulus(condition: str, snr: float | str) -> str:
    """The name of an intelligibility stimulus: ``<condition>@<snr>`` (``-6``, ``clean``)."""
    return f"{condition}@{snr if isinstance(snr, str) else format(float(snr), 'g')}"


def grid_keywords(text: str) -> dict[str, str] | None:
    """The letter and digit of a GRID sentence (``bin blue at z six please`` -> z, 6), or None
    for a sentence that does not follow GRID's grammar."""
    words = text.lower().split()
    if len(words) != 6 or words[3] not in GRID_LETTERS or words[4] not in GRID_DIGITS:
        return None
    return {"letter": words[3], "digit": str(GRID_DIGITS.index(words[4]))}


@dataclass
class Definition:
    """A loaded (and, unless told otherwise, verified) test definition."""

    path: Path
    name: str
    seed: int
    systems: list[str]
    pairs: list[tuple[str, str]]
    reference: str | None
    sentences: list[Sentence]
    mode: str = "ab"
    conditions: list[str] = field(default_factory=list)
    snrs: list[float] = field(default_factory=list)
    noise: str | None = None
    by_hash: dict[str, Video] = field(default_factory=dict)
    by_utt: dict[str, Sentence] = field(default_factory=dict)

    @property
    def utts(self) -> list[str]:
        return [s.utt for s in self.sentences]

    @property
    def has_reference(self) -> bool:
        if self.reference is None:
            return False
        key = stimulus(self.reference, CLEAN) if self.mode == "intelligibility" else self.reference
        return all(key in s.videos for s in self.sentences)


def video_duration(path: str | os.PathLike) -> float:
    """A video's duration in seconds: its frames over its rate (the error names the file)."""
    from vsynth.media import probe_video

    info = probe_video(path, decode=False)
    if not info.num_frames or not info.frame_rate:
        raise ValueError(f"{path}: cannot tell the video's duration (no frame count or rate)")
    return info.num_frames / info.frame_rate


def build(
    out: str | os.PathLike,
    videos: dict[str, dict[str, str | os.PathLike]],
    texts: dict[str, str] | None = None,
    pairs: list[tuple[str, str]] | None = None,
    reference: dict[str, str | os.PathLike] | None = None,
    name: str = "A/B test",
    seed: int = 0,
    mode: str = "ab",
    systems: list[str] | None = None,
    conditions: list[str] | None = None,
    snrs: list[float] | None = None,
    noise: str | None = None,
    durations: bool = True,
) -> dict:
    """The definition of the stimuli (``{name: {utt: file}}``; the systems' names, or for the
    intelligibility mode ``<condition>@<snr>``), over the sentences every stimulus has, hashed now;
    written atomically to ``out``. Paths are stored relative to ``out``'s directory, so the package
    can be moved. ``pairs`` (the A/B mode) defaults to every pair of systems; ``durations`` reads
    each video's duration (off only for tests on placeholder files)."""
    from vsynth.utils.fileio import write_json

    out = Path(out)
    if mode not in MODES:
        raise ValueError(f"{out}: unknown test mode {mode!r} (one of {', '.join(MODES)})")
    systems = list(systems or videos)
    if mode == "ab" and len(systems) < 2:
        raise ValueError(f"{out}: an A/B test needs two or more systems, got {systems}")
    if not systems:
        raise ValueError(f"{out}: a viewing test needs at least one system")
    for reserved in (REFERENCE, AUDIO):
        if reserved in systems:
            raise ValueError(f"{out}: '{reserved}' is a reserved condition's name, not a system's")
    pairs = [tuple(p) for p in (pairs or itertools.combinations(systems, 2))] if mode == "ab" else []
    for p in pairs:
        if len(p) != 2 or p[0] == p[1] or not set(p) <= set(systems):
            raise ValueError(f"{out}: pair {list(p)} is not two of the systems {systems}")
    if mode == "mos" and reference is None:
        raise ValueError(f"{out}: a MOS test with a hidden reference needs the real recordings")
    if mode == "intelligibility":
        conditions = list(conditions or [*systems, REFERENCE, AUDIO])
        snrs = [float(x) for x in (snrs or [])]
        if not snrs:
            raise ValueError(f"{out}: an intelligibility test needs one or more SNRs")
        wanted = [stimulus(c, x) for c in conditions for x in snrs] + [stimulus(REFERENCE, CLEAN)]
        missing = [k for k in wanted if k not in videos]
        if missing:
            raise ValueError(f"{out}: no videos of stimulus {missing[0]}")
    utts = sorted(set.intersection(*(set(v) for v in videos.values())))
    if reference is not None:
        utts = [u for u in utts if u in reference]
    texts = texts or {}
    keywords = {}
    if mode == "intelligibility":
        keywords = {u: grid_keywords(texts.get(u, "")) for u in utts}
        utts = [u for u in utts if keywords[u]]
    if not utts:
        raise ValueError(
            f"{out}: no sentence has a video of every stimulus"
            + (" and GRID's letter and digit in its transcript" if mode == "intelligibility" else "")
        )
    base = out.parent.resolve()

    def entry(path) -> dict:
        p = Path(path).resolve()
        if not p.is_file():
            raise ValueError(f"{out}: video {path} does not exist")
        return {"path": os.path.relpath(p, base), "sha256": sha256_file(p)}

    sentences = []
    for utt in utts:
        vids = {s: entry(videos[s][utt]) for s in videos}
        if reference is not None:
            vids[REFERENCE] = entry(reference[utt])
        by_sha: dict[str, str] = {}
        for k, v in vids.items():
            if v["sha256"] in by_sha:
                raise ValueError(
                    f"{out}: the videos of {by_sha[v['sha256']]} and {k} for {utt} are the same file content: "
                    "viewers could not tell them apart"
                )
            by_sha[v["sha256"]] = k
        if durations:
            for v in vids.values():
                v["duration"] = round(video_duration(base / v["path"]), 4)
        sentences.append({"utt": utt, "text": texts.get(utt, ""), "keywords": keywords.get(utt), "videos": vids})
    obj = {
        "version": VERSION,
        "mode": mode,
        "name": name,
        "seed": int(seed),
        "systems": systems,
        "pairs": [list(p) for p in pairs],
        "reference": REFERENCE if reference is not None or mode == "intelligibility" else None,
        "conditions": conditions or [],
        "snrs": snrs or [],
        "noise": noise,
        "sentences": sentences,
    }
    write_json(obj, out)
    return obj


def load(path: str | os.PathLike, verify: bool = True) -> Definition:
    """Read a definition; with ``verify`` every video must exist and hash to its recorded SHA-256
    (the error names the first that does not)."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a test definition (invalid JSON: {e})") from None
    if not isinstance(obj, dict) or obj.get("version") not in (1, VERSION):
        raise ValueError(f"{path}: not a version-1 or version-{VERSION} test definition")
    try:
        mode = str(obj.get("mode", "ab"))
        if mode not in MODES:
            raise ValueError(f"{path}: unknown test mode {mode!r} (one of {', '.join(MODES)})")
        systems = [str(s) for s in obj["systems"]]
        pairs = [(str(a), str(b)) for a, b in obj.get("pairs", [])]
        reference = obj.get("reference")
        conditions = [str(c) for c in obj.get("conditions", [])]
        snrs = [float(x) for x in obj.get("snrs", [])]
        base = path.parent.resolve()
        sentences = []
        for s in obj["sentences"]:
            vids = {
                k: Video((base / v["path"]).resolve(), str(v["sha256"]), v.get("duration"))
                for k, v in s["videos"].items()
            }
            wanted = systems if mode != "intelligibility" else [stimulus(c, x) for c in conditions for x in snrs]
            missing = [k for k in wanted if k not in vids]
            if missing:
                raise ValueError(f"{path}: sentence {s['utt']} has no video of {missing}")
            kw = s.get("keywords")
            if mode == "intelligibility" and not (isinstance(kw, dict) and {"letter", "digit"} <= set(kw)):
                raise ValueError(f"{path}: sentence {s['utt']} has no keywords (letter and digit)")
            sentences.append(Sentence(str(s["utt"]), str(s.get("text", "")), vids, kw))
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, ValueError) and str(e).startswith(str(path)):
            raise
        raise ValueError(f"{path}: malformed test definition ({type(e).__name__}: {e})") from None
    for a, b in pairs:
        if a not in systems or b not in systems or a == b:
            raise ValueError(f"{path}: pair {[a, b]} is not two of the systems {systems}")
    if (mode == "ab" and len(pairs) == 0) or not sentences:
        raise ValueError(f"{path}: a test definition needs at least one pair and one sentence")
    d = Definition(
        path.resolve(),
        str(obj.get("name", "A/B test")),
        int(obj.get("seed", 0)),
        systems,
        pairs,
        reference,
        sentences,
        mode,
        conditions,
        snrs,
        obj.get("noise"),
    )
    for s in sentences:
        d.by_utt[s.utt] = s
        for v in s.videos.values():
            d.by_hash[v.sha256] = v
    if verify:
        for s in sentences:
            for k, v in s.videos.items():
                if not v.path.is_file():
                    raise ValueError(f"{path}: the video of {k} for {s.utt} ({v.path}) does not exist")
                got = sha256_file(v.path)
                if got != v.sha256:
                    raise ValueError(
                        f"{path}: the video of {k} for {s.utt} ({v.path}) has SHA-256 {got[:12]}..., "
                        f"not the {v.sha256[:12]}... the definition records: it changed after packaging "
                        "(package the test again)"
                    )
                if v.duration is None:  # a version-1 definition
                    try:
                        v.duration = video_duration(v.path)
                    except Exception:  # noqa: BLE001 - a placeholder file: no duration, no play-through rule
                        v.duration = None
    return d

"""The A/B test definition (``test.json``): the systems, the pairs to compare, and for every test
sentence the video of each system, each named by a path relative to the definition and its SHA-256.
A vote stores the hashes of the two videos it was cast on, so it always refers to exactly the
videos that were shown; the server refuses a definition whose files no longer match.

Layout (version 1)::

    {"version": 1, "name": "...", "seed": 0, "systems": ["PHDV", "HSMM"],
     "pairs": [["PHDV", "HSMM"]], "reference": "reference" | null,
     "sentences": [{"utt": "s1-bbaz6p", "text": "bin blue at z six please",
                    "videos": {"PHDV": {"path": "video/PHDV/s1-bbaz6p.mp4", "sha256": "..."}, ...}}]}

``reference`` names the entry of ``videos`` that holds the real recording (the attention check's
obvious answer); it is not one of ``systems``.
"""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from vsynth.utils.fileio import sha256_file

VERSION = 1
REFERENCE = "reference"


@dataclass
class Video:
    path: Path  # absolute
    sha256: str


@dataclass
class Sentence:
    utt: str
    text: str
    videos: dict[str, Video]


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
    by_hash: dict[str, Video] = field(default_factory=dict)
    by_utt: dict[str, Sentence] = field(default_factory=dict)

    @property
    def utts(self) -> list[str]:
        return [s.utt for s in self.sentences]

    @property
    def has_reference(self) -> bool:
        return self.reference is not None and all(self.reference in s.videos for s in self.sentences)


def build(
    out: str | os.PathLike,
    videos: dict[str, dict[str, str | os.PathLike]],
    texts: dict[str, str] | None = None,
    pairs: list[tuple[str, str]] | None = None,
    reference: dict[str, str | os.PathLike] | None = None,
    name: str = "A/B test",
    seed: int = 0,
) -> dict:
    """The definition of the videos of each system (``{system: {utt: file}}``), over the sentences
    every system has, hashed now; written atomically to ``out``. Paths are stored relative to
    ``out``'s directory, so the package can be moved. ``pairs`` defaults to every pair of systems."""
    from vsynth.utils.fileio import write_json

    out = Path(out)
    systems = list(videos)
    if len(systems) < 2:
        raise ValueError(f"{out}: an A/B test needs two or more systems, got {systems}")
    if REFERENCE in systems:
        raise ValueError(f"{out}: '{REFERENCE}' is the real recording's name, not a system's")
    pairs = [tuple(p) for p in (pairs or itertools.combinations(systems, 2))]
    for p in pairs:
        if len(p) != 2 or p[0] == p[1] or not set(p) <= set(systems):
            raise ValueError(f"{out}: pair {list(p)} is not two of the systems {systems}")
    utts = sorted(set.intersection(*(set(v) for v in videos.values())))
    if reference is not None:
        utts = [u for u in utts if u in reference]
    if not utts:
        raise ValueError(f"{out}: no sentence has a video of every system")
    base = out.parent.resolve()
    texts = texts or {}

    def entry(path) -> dict:
        p = Path(path).resolve()
        if not p.is_file():
            raise ValueError(f"{out}: video {path} does not exist")
        return {"path": os.path.relpath(p, base), "sha256": sha256_file(p)}

    sentences = []
    for utt in utts:
        vids = {s: entry(videos[s][utt]) for s in systems}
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
        sentences.append({"utt": utt, "text": texts.get(utt, ""), "videos": vids})
    obj = {
        "version": VERSION,
        "name": name,
        "seed": int(seed),
        "systems": systems,
        "pairs": [list(p) for p in pairs],
        "reference": REFERENCE if reference is not None else None,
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
    if not isinstance(obj, dict) or obj.get("version") != VERSION:
        raise ValueError(f"{path}: not a version-{VERSION} test definition")
    try:
        systems = [str(s) for s in obj["systems"]]
        pairs = [(str(a), str(b)) for a, b in obj["pairs"]]
        reference = obj.get("reference")
        base = path.parent.resolve()
        sentences = []
        for s in obj["sentences"]:
            vids = {k: Video((base / v["path"]).resolve(), str(v["sha256"])) for k, v in s["videos"].items()}
            missing = [k for k in systems if k not in vids]
            if missing:
                raise ValueError(f"{path}: sentence {s['utt']} has no video of {missing}")
            sentences.append(Sentence(str(s["utt"]), str(s.get("text", "")), vids))
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, ValueError) and str(e).startswith(str(path)):
            raise
        raise ValueError(f"{path}: malformed test definition ({type(e).__name__}: {e})") from None
    for a, b in pairs:
        if a not in systems or b not in systems or a == b:
            raise ValueError(f"{path}: pair {[a, b]} is not two of the systems {systems}")
    if len(pairs) == 0 or not sentences:
        raise ValueError(f"{path}: a test definition needs at least one pair and one sentence")
    d = Definition(
        path.resolve(), str(obj.get("name", "A/B test")), int(obj.get("seed", 0)), systems, pairs, reference, sentences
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
    return d

"""Syllabification of ARPAbet words by the maximum-onset principle within English phonotactics:
the consonants between two vowels go to the next syllable as far as they form a legal English
onset, the rest close the previous syllable."""

from __future__ import annotations

from vsynth.phones import CMUDICT_PHONES, VOWELS

_SINGLE = set(CMUDICT_PHONES) - VOWELS - {"ng"}  # every consonant but ng
_CLUSTERS = {
    ("p", "l"),
    ("p", "r"),
    ("p", "y"),
    ("b", "l"),
    ("b", "r"),
    ("b", "y"),
    ("t", "r"),
    ("t", "w"),
    ("t", "y"),
    ("d", "r"),
    ("d", "w"),
    ("d", "y"),
    ("k", "l"),
    ("k", "r"),
    ("k", "w"),
    ("k", "y"),
    ("g", "l"),
    ("g", "r"),
    ("g", "w"),
    ("g", "y"),
    ("f", "l"),
    ("f", "r"),
    ("f", "y"),
    ("th", "r"),
    ("th", "w"),
    ("sh", "r"),
    ("v", "y"),
    ("m", "y"),
    ("n", "y"),
    ("hh", "y"),
    ("hh", "w"),
    ("l", "y"),
    ("s", "l"),
    ("s", "w"),
    ("s", "p"),
    ("s", "t"),
    ("s", "k"),
    ("s", "m"),
    ("s", "n"),
    ("s", "f"),
    ("s", "p", "l"),
    ("s", "p", "r"),
    ("s", "p", "y"),
    ("s", "t", "r"),
    ("s", "t", "y"),
    ("s", "k", "l"),
    ("s", "k", "r"),
    ("s", "k", "w"),
    ("s", "k", "y"),
    ("s", "m", "y"),
}
LEGAL_ONSETS: frozenset[tuple[str, ...]] = frozenset({(c,) for c in _SINGLE} | _CLUSTERS | {()})


def syllabify(phones: list[str]) -> list[list[int]]:
    """Indices of the phones of each syllable. A word without a vowel is one syllable."""
    nuclei = [i for i, p in enumerate(phones) if p in VOWELS]
    if not nuclei:
        return [list(range(len(phones)))]
    starts = [0]
    for a, b in zip(nuclei, nuclei[1:]):
        cluster = phones[a + 1 : b]
        split = len(cluster)  # default: every consonant is onset of... nothing, shrink below
        for k in range(len(cluster) + 1):  # k consonants stay in the coda; the rest is the onset
            if tuple(cluster[k:]) in LEGAL_ONSETS:
                split = k
                break
        starts.append(a + 1 + split)
    ends = starts[1:] + [len(phones)]
    return [list(range(s, e)) for s, e in zip(starts, ends)]

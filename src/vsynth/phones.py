"""The 41-symbol phone set: the 39 CMUdict phones without stress, plus ``sil`` and ``sp``.

``conf/phones.txt`` lists the same symbols with their integer ids and documents how the aligner's
symbols map onto them; a test keeps the two in agreement.
"""

from __future__ import annotations

import re

CMUDICT_PHONES: tuple[str, ...] = (
    "aa",
    "ae",
    "ah",
    "ao",
    "aw",
    "ay",
    "b",
    "ch",
    "d",
    "dh",
    "eh",
    "er",
    "ey",
    "f",
    "g",
    "hh",
    "ih",
    "iy",
    "jh",
    "k",
    "l",
    "m",
    "n",
    "ng",
    "ow",
    "oy",
    "p",
    "r",
    "s",
    "sh",
    "t",
    "th",
    "uh",
    "uw",
    "v",
    "w",
    "y",
    "z",
    "zh",
)
SILENCE = "sil"  # utterance-initial and -final silence
SHORT_PAUSE = "sp"  # a pause between words
PHONES: tuple[str, ...] = (SILENCE, SHORT_PAUSE) + CMUDICT_PHONES
PHONE_TO_ID: dict[str, int] = {p: i for i, p in enumerate(PHONES)}
VOWELS: frozenset[str] = frozenset(
    {"aa", "ae", "ah", "ao", "aw", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"}
)

_STRESS = re.compile(r"[012]$")


def normalise_phone(symbol: str) -> str:
    """Map an ARPAbet symbol with or without stress (``AH0``, ``ah``) to the 41-symbol set."""
    phone = _STRESS.sub("", symbol.strip()).lower()
    if phone not in PHONE_TO_ID:
        raise ValueError(f"'{symbol}' is not in the 41-symbol phone set")
    return phone


def read_phone_table(path) -> dict[str, int]:
    """Read a ``<symbol> <id>`` table such as conf/phones.txt ('#' starts a comment line)."""
    table: dict[str, int] = {}
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            parts = line.split()
            if len(parts) != 2 or not parts[1].isdigit():
                raise ValueError(f"{path}:{lineno}: expected '<symbol> <id>'")
            if parts[0] in table:
                raise ValueError(f"{path}:{lineno}: duplicate symbol '{parts[0]}'")
            table[parts[0]] = int(parts[1])
    return table

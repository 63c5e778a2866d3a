"""Text normalisation: a typed English sentence -> lower-case words and phrase breaks.

- Unicode is folded to ASCII where that keeps the letters (``café`` -> ``cafe``, curly quotes and
  dashes to their ASCII forms); any other letter or symbol (Cyrillic, CJK, emoji, ...) is an error
  that names it.
- Numbers become words with num2words: cardinals (``1,250``, ``-3``, ``3.14``), ordinals (``5th``),
  years (a bare four-digit number from 1100 to 2099), times (``3:30``, ``3 pm``), percentages and
  simple currency (``$12.50``, ``£3``, ``€40``).
- Common abbreviations are expanded (``Dr.`` -> ``doctor``, ``e.g.`` -> ``for example``, ``St.`` ->
  ``saint`` before a name, else ``street``); capitalised
  letter strings that CMUdict does not know (``BBC``) are spelt out letter by letter.
- Punctuation becomes phrase breaks: ``, ; : ( ) -- ...`` a minor break, ``. ! ?`` inside the line a
  major one; quotes are not read. Each break is a pause (``sp``) in the phone sequence; the line's ends are silences.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass, field

from num2words import num2words

MINOR, MAJOR = "minor", "major"


class TextError(ValueError):
    """A sentence the front end cannot read; the message names it."""


ABBREVIATIONS = {
    "mr": "mister",
    "mrs": "missus",
    "ms": "miz",
    "dr": "doctor",
    "prof": "professor",
    "st": "saint",  # or street, see normalise
    "jr": "junior",
    "sr": "senior",
    "vs": "versus",
    "etc": "et cetera",
    "approx": "approximately",
    "dept": "department",
    "no": "number",  # only before a digit, see below
    "e.g": "for example",
    "i.e": "that is",
    "a.m": "a m",
    "p.m": "p m",
    "am": "a m",  # only after a number (3 am)
    "pm": "p m",
}
SYMBOLS = {"&": "and", "+": "plus", "@": "at", "=": "equals", "#": "number", "%": "percent"}
CURRENCY = {
    "$": ("dollar", "dollars", "cent", "cents"),
    "£": ("pound", "pounds", "penny", "pence"),
    "€": ("euro", "euros", "cent", "cents"),
}
_FOLD = {
    "\u2018": "'",
    "\u2019": "'",
    "\u201c": '"',
    "\u201d": '"',
    "\u2013": " -- ",
    "\u2014": " -- ",
    "\u2026": "...",
    "\u00a0": " ",
}
_ALLOWED = re.compile(r"[A-Za-z0-9\s.,;:!?'\"()\[\]\-/&+@=#%$£€]")
_TOKEN = re.compile(
    r"""(?P<money>[$£€](?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?)
      | (?P<time>\d{1,2}:\d\d)
      | (?P<ordinal>\d+(?:st|nd|rd|th))\b
      | (?P<number>-?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?%?)
      | (?P<abbrev>(?:[A-Za-z]\.){2,}|[A-Za-z]+\.(?!\.))
      | (?P<word>[A-Za-z]+(?:'[A-Za-z]+)*'?)
      | (?P<minor>\.\.\.|[,;:()\[\]]|--+|-(?=\s))
      | (?P<major>[.!?]+)
      | (?P<quote>")
      | (?P<symbol>[&+@=#%/])
      | (?P<hyphen>-)
      | (?P<space>\s+)""",
    re.VERBOSE,
)


@dataclass
class Sentence:
    """A normalised sentence: its words and, after word i, the break (if any) in ``breaks[i]``."""

    utt: str
    original: str
    words: list[str] = field(default_factory=list)
    breaks: dict[int, str] = field(default_factory=dict)

    def add_break(self, kind: str) -> None:
        if not self.words:
            return  # nothing to pause after: a leading break is part of the initial silence
        last = len(self.words) - 1
        if self.breaks.get(last) != MAJOR:
            self.breaks[last] = kind


def _fold(text: str, where: str) -> str:
    text = "".join(_FOLD.get(ch, ch) for ch in text)
    out = []
    for ch in unicodedata.normalize("NFKD", text):
        if unicodedata.combining(ch):
            continue  # accents off Latin letters
        if not _ALLOWED.fullmatch(ch):
            name = unicodedata.name(ch, "unnamed")
            raise TextError(
                f"{where}: unsupported character '{ch}' (U+{ord(ch):04X} {name}); "
                "the front end reads English in Latin letters"
            )
        out.append(ch)
    return "".join(out)


def _say(number: int, **kwargs) -> list[str]:
    """num2words' reading of ``number`` as separate words ("twenty-seven," -> twenty seven)."""
    return re.sub(r"[-,]", " ", num2words(number, **kwargs)).split()


def _cardinal(digits: str) -> list[str]:
    value = digits.replace(",", "")
    if "." in value:
        whole, frac = value.split(".", 1)
        return _say(int(whole or 0)) + ["point"] + [_say(int(d))[0] for d in frac]
    return _say(int(value))


def _money(token: str) -> list[str]:
    one, many, sub_one, sub_many = CURRENCY[token[0]]
    value = token[1:].replace(",", "")
    whole, _, frac = value.partition(".")
    n = int(whole or 0)
    cents = int((frac + "00")[:2]) if frac else 0
    words = _say(n) + [one if n == 1 else many]
    if cents:
        words += ["and"] + _say(cents) + [sub_one if cents == 1 else sub_many]
    return words


def _year_or_number(token: str) -> list[str]:
    if re.fullmatch(r"\d{4}", token) and 1100 <= int(token) <= 2099:
        return _say(int(token), to="year")
    return _cardinal(token)


def normalise(utt: str, text: str, known_word=lambda w: True) -> Sentence:
    """``text`` as words and breaks. ``known_word`` tells the dictionary's words apart, so that
    unknown all-capital strings are spelt out. Raises TextError naming ``utt``."""
    where = f"sentence {utt}"
    folded = _fold(text, where)
    sent = Sentence(utt, text)
    tokens = [(m.lastgroup, m.group()) for m in _TOKEN.finditer(folded)]
    covered = sum(len(t) for _, t in tokens)
    if covered != len(folded):
        raise TextError(f"{where}: cannot read '{folded}'")
    tokens = [(k, t) for k, t in tokens if k not in ("space", "hyphen", "quote")]
    for i, (kind, tok) in enumerate(tokens):
        nxt = tokens[i + 1] if i + 1 < len(tokens) else (None, "")
        prev = tokens[i - 1] if i > 0 else (None, "")
        if kind == "money":
            sent.words += _money(tok)
        elif kind == "time":
            h, m = tok.split(":")
            sent.words += _say(int(h))
            if int(m) == 0:
                sent.words += [] if nxt[1].lower().strip(".") in ("am", "pm", "a.m", "p.m") else ["o'clock"]
            else:
                sent.words += (["oh"] if m[0] == "0" else []) + _say(int(m))
        elif kind == "ordinal":
            sent.words += _say(int(tok[:-2]), to="ordinal")
        elif kind == "number":
            percent = tok.endswith("%")
            core = tok.rstrip("%")
            negative = core.startswith("-")
            core = core.lstrip("-")
            sent.words += (["minus"] if negative else []) + _year_or_number(core) + (["percent"] if percent else [])
        elif kind in ("abbrev", "word"):
            key = tok.lower().rstrip(".")
            after_number = prev[0] in ("number", "time")
            if kind == "abbrev" and key == "st":  # St. Paul, but Downing St.
                sent.words.append("saint" if nxt[0] == "word" and nxt[1][:1].isupper() else "street")
            elif kind == "abbrev" and key in ABBREVIATIONS and (key != "no" or nxt[0] == "number"):
                sent.words += ABBREVIATIONS[key].split()
            elif key in ("am", "pm") and after_number:
                sent.words += ABBREVIATIONS[key].split()
            elif kind == "abbrev" and "." in key:  # initials: U.S. -> u s
                sent.words += [c for c in key if c.isalpha()]
            elif tok.isupper() and len(tok) > 1 and not known_word(key):
                sent.words += list(key)  # BBC -> b b c
            else:
                sent.words.append(key)
            if kind == "abbrev" and tok.endswith(".") and key not in ABBREVIATIONS and "." not in key:
                sent.add_break(MAJOR)  # a word ending a sentence
        elif kind in (MAJOR, MINOR):
            sent.add_break(kind)
        elif kind == "symbol":
            if tok == "/":
                sent.words.append("slash")
            else:
                sent.words += SYMBOLS[tok].split()
    sent.breaks = {i: b for i, b in sent.breaks.items() if i < len(sent.words) - 1}  # none after the last word
    sent.words = [w if w == "'s" else w.strip("'") for w in sent.words]
    if not sent.words or not all(sent.words):
        raise TextError(f"{where}: no words to say in '{text}'")
    return sent

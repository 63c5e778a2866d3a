"""Text normalisation: a typed English sentence -> lower-case words and phrase breaks.

- Unicode is folded to ASCII where that keeps the letters (``café`` -> ``cafe``, curly quotes and
  dashes to their ASCII forms); any other letter or symbol (Cyrillic, CJK, emoji, ...) is an error
  that names it.
- Numbers become words with num2words: cardinals (``1,250``, ``-3``, ``3.14``), ordinals (``5th``),
  years (a bare four-digit number from 1100 to 2099), times (``3:30``, ``3 pm``), percentages and
  simple currency (``$12.50``, ``£3``, ``€40``); ranges ``3-5`` and ``3–5`` are "three to five".
- Digit strings that are not quantities are read digit by digit, their leading zeros kept
  (``007`` "zero zero seven"): telephone-style numbers (``555-0199``, ``555-123-4567``,
  ``(020) 7946 0958``, ``+44 20 7946 0958``) and any number written with a leading zero.
- Dates: ISO ``2025-12-05`` and numeric ``12/05/2025`` (also ``12.05.2025``, ``12-05-2025``, two-digit
  years) are read "the twelfth of may twenty twenty five". The locale rule: a numeric date is
  day/month/year, as in British English (the GRID speakers'), unless its first field cannot be a
  month-day pair that way round (``12/25/2025``: the second field is over 12 and the first is not),
  when it is month/day/year; a date with no valid reading either way is read as digits. Written
  dates: ``5 May 2027`` -> "the fifth of may ...", ``May 5, 2027`` and ``May 5th`` -> "may fifth ...".
- Common abbreviations are expanded (``Dr.`` -> ``doctor``, ``e.g.`` -> ``for example``, ``St.`` ->
  ``saint`` before a name, else ``street``). A word CMUdict does not know is spelt out letter by
  letter when it is written in capitals (``BBC``) or cannot be pronounced as a word (no vowel
  letter, or more than five consonant letters in a row: ``xkcd``, ``mvp``); any other (``fnurk``)
  goes to letter to sound.
- Punctuation becomes phrase breaks: ``, ; : ( ) -- ...`` a minor break, ``. ! ?`` inside the line a
  major one; quotes are not read. Each break is a pause (``sp``) in the phone sequence; the line's ends are silences.
"""

from __future__ import annotations

import calendar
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
MONTHS = ("january", "february", "march", "april", "may", "june", "july", "august", "september", "october",
          "november", "december")
_MONTH_ABBREVIATIONS = {m[:3]: m for m in MONTHS} | {"sept": "september"}
_DIGIT_NAMES = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")
_ALLOWED = re.compile(r"[A-Za-z0-9\s.,;:!?'\"()\[\]\-/&+@=#%$£€]")
_TOKEN = re.compile(
    r"""(?P<date_iso>\d{4}-\d{2}-\d{2})(?![\d-])
      | (?P<date_numeric>\d{1,2}(?P<sep>[/.-])\d{1,2}(?P=sep)(?:\d{4}|\d{2}))(?![\d/.-]\d)
      | (?P<telephone>\+\d{1,3}(?:[\x20-]\(?\d{1,5}\)?){2,}|\(\d{2,5}\)\x20?\d{3,4}(?:[\x20-]\d{3,4}){1,2}
          |\d{2,5}(?:-\d{2,5}){2,}|\d{2,5}-0\d{1,4}|\d{3}-\d{4})(?![\d-])
      | (?P<range>\d+(?:\.\d+)?-\d+(?:\.\d+)?)(?![\d-])
      | (?P<money>[$£€](?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?)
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
    text = re.sub(r"(?<=\d)[\u2013\u2014](?=\d)", "-", text)  # 3–5: a range, not a break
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


def _digits(token: str) -> list[str]:
    """Digit by digit, zeros kept: telephone numbers, codes (``+`` is "plus")."""
    return (["plus"] if token.startswith("+") else []) + [_DIGIT_NAMES[int(c)] for c in token if c.isdigit()]


def _two_digit_year(yy: str) -> list[str]:
    return ["oh", _DIGIT_NAMES[int(yy[1])]] if yy[0] == "0" else _say(int(yy))


def _date(day: int, month: int, year: str) -> list[str] | None:
    """"the <day>th of <month> <year>", or None where day and month cannot be a date."""
    if not 1 <= month <= 12:
        return None
    leap_year = int(year) if len(year) == 4 else 2000  # a two-digit year: any leap year will do
    if not 1 <= day <= calendar.monthrange(leap_year, month)[1]:
        return None
    said = _say(int(year), to="year") if len(year) == 4 else _two_digit_year(year)
    return ["the"] + _say(day, to="ordinal") + ["of", MONTHS[month - 1]] + said


def _numeric_date(token: str) -> list[str]:
    """ISO (year-month-day) or numeric (day/month/year, else month/day/year: the module's locale
    rule) dates; digit by digit where neither reading is a date."""
    parts = re.split(r"[/.-]", token)
    if len(parts[0]) == 4:
        words = _date(int(parts[2]), int(parts[1]), parts[0])
    else:
        day, month, year = int(parts[0]), int(parts[1]), parts[2]
        words = _date(day, month, year) or _date(month, day, year)
    return words or _digits(token)


def _month(token: str) -> str | None:
    """The month a capitalised word names (``May``, ``Dec``, ``Sept.``), else None."""
    key = token.lower().rstrip(".")
    if not token[:1].isupper():
        return None
    return key if key in MONTHS else _MONTH_ABBREVIATIONS.get(key)


def _day(token: str) -> int | None:
    m = re.fullmatch(r"(\d{1,2})(?:st|nd|rd|th)?", token)
    return int(m.group(1)) if m and 1 <= int(m.group(1)) <= 31 else None


_CONSONANT_RUN = re.compile(r"[^aeiouy']{6,}")


def pronounceable(word: str) -> bool:
    """Whether letter to sound can read ``word`` as a word: it has a vowel letter (y counts after the
    first letter) and no more than five consonant letters in a row (strengths has five)."""
    w = word.lower()
    has_vowel = any(c in "aeiou" for c in w) or "y" in w[1:]
    return has_vowel and not _CONSONANT_RUN.search(w)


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
    day_after_month = set()  # tokens read as the day of the month before them (May 5 -> may fifth)
    for i, (kind, tok) in enumerate(tokens):
        nxt = tokens[i + 1] if i + 1 < len(tokens) else (None, "")
        prev = tokens[i - 1] if i > 0 else (None, "")
        if kind in ("date_iso", "date_numeric"):
            sent.words += _numeric_date(tok)
        elif kind == "telephone":
            sent.words += _digits(tok)
        elif kind == "range":
            low, high = tok.split("-")
            sent.words += _year_or_number(low) + ["to"] + _year_or_number(high)
        elif kind in ("number", "ordinal") and i in day_after_month:
            sent.words += _say(_day(tok), to="ordinal")
        elif kind == "number" and _day(tok) and nxt[0] == "word" and _month(nxt[1]):
            sent.words += ["the"] + _say(_day(tok), to="ordinal") + ["of"]  # 5 May -> the fifth of may
        elif kind == "money":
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
            if re.fullmatch(r"0\d+", core):  # a leading zero: a code, not a quantity (007)
                said = _digits(core)
            else:
                said = _year_or_number(core)
            sent.words += (["minus"] if negative else []) + said + (["percent"] if percent else [])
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
            elif _month(tok) and nxt[0] in ("number", "ordinal") and _day(nxt[1]):
                sent.words.append(_month(tok))
                day_after_month.add(i + 1)
            elif not known_word(key) and ((tok.isupper() and len(tok) > 1) or not pronounceable(key)):
                sent.words += [c for c in key if c.isalpha()]  # BBC -> b b c, xkcd -> x k c d
            elif kind == "abbrev" and _month(tok) and tok.endswith("."):
                sent.words.append(_month(tok))
            else:
                sent.words.append(key)
            month_abbreviation = key in _MONTH_ABBREVIATIONS and key not in MONTHS  # Dec. 5
            if kind == "abbrev" and tok.endswith(".") and key not in ABBREVIATIONS and "." not in key \
                    and not month_abbreviation:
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

"""HTS question files: one tested parser.

A line is ``QS "name" {pattern,pattern,...}`` (HTK wildcards: ``*`` any string, ``?`` one character);
blank lines and lines starting with ``#`` are ignored. Every pattern must match a whole label, so
patterns are anchored. Malformed lines raise, naming the file and line number.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import cached_property

_LINE = re.compile(r'^QS\s+"(?P<name>[^"\s]+)"\s+\{(?P<patterns>[^{}]*)\}\s*$')


class QuestionFileError(ValueError):
    pass


@dataclass(frozen=True)
class Question:
    name: str
    patterns: tuple[str, ...]

    @cached_property
    def regex(self) -> re.Pattern:
        """The patterns as one anchored regular expression, compiled when first asked for (a
        question file's 668 take 0.5 s to compile, which checking the file need not pay)."""
        return re.compile("^(?:" + "|".join(wildcard_to_regex(p) for p in self.patterns) + ")$")

    @cached_property
    def literals(self) -> tuple[str, ...] | None:
        """The texts of a question whose every pattern is ``*text*`` with no wildcard inside (488 of
        the 668 of conf/questions): the question is then whether the label contains one of them, a
        substring test that answers as :attr:`regex` does in 60% of its time (the duration model asks
        every question of every phone) and needs no compiling. None for the other questions."""
        inner = tuple(p[1:-1] for p in self.patterns
                      if len(p) >= 2 and p[0] == p[-1] == "*" and not any(c in "*?" for c in p[1:-1]))
        return inner if len(inner) == len(self.patterns) else None

    def __call__(self, label: str) -> bool:
        texts = self.literals
        if texts is None:
            return self.regex.match(label) is not None
        if len(texts) == 1:
            return texts[0] in label
        return any(map(label.__contains__, texts))


def wildcard_to_regex(pattern: str) -> str:
    return "".join(".*" if ch == "*" else "." if ch == "?" else re.escape(ch) for ch in pattern)


def parse_questions(path: str | os.PathLike) -> list[Question]:
    with open(path, encoding="utf-8") as f:
        return parse_question_text(f.read(), path)


def parse_question_text(text: str, path: str | os.PathLike = "questions") -> list[Question]:
    """The questions of a question file's text (``path`` names it in errors)."""
    questions: list[Question] = []
    seen: set[str] = set()
    for lineno, line in enumerate(text.split("\n"), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        m = _LINE.match(line)
        if not m:
            raise QuestionFileError(f"{path}:{lineno}: expected 'QS \"name\" {{pattern,...}}', got '{line}'")
        name = m.group("name")
        patterns = tuple(p.strip() for p in m.group("patterns").split(","))
        if not patterns or any(not p for p in patterns):
            raise QuestionFileError(f"{path}:{lineno}: question {name} has an empty pattern")
        if any(re.search(r"\s", p) for p in patterns):
            raise QuestionFileError(f"{path}:{lineno}: question {name} has a pattern with white space")
        if name in seen:
            raise QuestionFileError(f"{path}:{lineno}: question {name} is defined twice")
        seen.add(name)
        questions.append(Question(name, patterns))
    if not questions:
        raise QuestionFileError(f"{path}: no questions")
    return questions

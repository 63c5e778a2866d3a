"""Numeric inputs that hold for a sentence unlike any in training (issue 39): one implementation for
every model that reads the labels' positions and counts (the duration model, the AAM networks, the
DV predictor).

Every training sentence of a corpus like GRID has the same six-word shape, and a user types
anything: a 40-word sentence has words at phrase positions 7 to 40 and counts of 40 that training
never saw. Three rules keep those inputs inside what the models learnt:

- **The AAM networks and the DV predictor read relative positions** (:func:`relative_position`,
  position / count in (0, 1], as the seed's utterance level of Table 1 already is): the seed's
  "position and number" of a syllable in its word and phrase and of a word in its phrase. On a
  six-word GRID phrase a relative position is the absolute one rescaled, so the networks see what
  the seed's features say; a 20-word sentence's word 10 is at 0.5, as GRID's third word is, where
  its absolute position 10 was clipped to 6, the last word's.
- **The duration model reads distances from the unit's edges, capped** (:func:`cap_position`): a
  position counted forwards and the same counted backwards, each at most :data:`EDGE_CAP` (first,
  last, or medial). Timing is where position matters most (phrase-initial and -final lengthening),
  and where GRID's grammar confounds it most: its second word is always a colour, its fourth a
  letter. With relative or finer positions the model gave every typed sentence's second word the
  colour word's length and its medial words a preposition's and a letter's (the length sweep with a
  cap of 3: 0.74 of the speaker's per-phone means against 0.91 at 2, dev phone RMSE 60.1 against
  60.8 ms). A word 10 of 20 is (2, 2), as GRID's second to fifth words are.
- **Every numeric input is clipped to its training range** (:class:`InputRange`), by every model
  that reads them, after its normalisation statistics are taken: a count of 40 words reads as the
  longest count training saw, never as 20 standard deviations beyond it. Each clipped frame or phone
  is counted (a column constant in training is clipped and not counted: the model learnt nothing of
  it), so a synthesis can say how much of a sentence lay outside what the model knows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EDGE_CAP = 2  # positions from a unit's start or end beyond this are "medial"


def relative_position(forward, count):
    """Element ``forward`` (1-based) of ``count`` as position / count, in (0, 1]: the seed's position
    and number (Table 1) in a form that stays inside (0, 1] at any length. On GRID's six-word
    phrases it is the absolute position rescaled, so it carries what the seed's does."""
    return np.asarray(forward, dtype=float) / np.asarray(count, dtype=float)


def cap_position(position, cap: int = EDGE_CAP):
    """A position counted from its unit's start or end (1-based, the label's forward and backward
    fields), capped at ``cap``: 1 and 2 for the first and the second, 2 for every unit further in."""
    return np.minimum(np.asarray(position), cap)


@dataclass
class InputRange:
    """The per-column range of a model's numeric inputs in training; :meth:`clip` brings any input
    into it."""

    low: np.ndarray
    high: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> InputRange:
        x = np.asarray(x, np.float64)
        if x.ndim != 2 or not len(x):
            raise ValueError(f"an input range needs a non-empty (rows, columns) array, not {x.shape}")
        return cls(x.min(0), x.max(0))

    def __post_init__(self):
        self.low, self.high = np.asarray(self.low, np.float64), np.asarray(self.high, np.float64)
        if self.low.shape != self.high.shape or np.any(self.low > self.high):
            raise ValueError("an input range needs low <= high, column by column")

    @property
    def varying(self) -> np.ndarray:
        """The columns that varied in training. A column constant there (GRID's six words an
        utterance) taught the model nothing of its values: clipped to its one value, it reads as
        every training input did, and it is not counted as outside."""
        return self.high > self.low

    def clip(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x`` clipped column by column, and a (rows,) mask of the rows that had a value outside
        the range of a column that varied in training."""
        x = np.asarray(x)
        if x.shape[-1] != len(self.low):
            raise ValueError(f"inputs of {x.shape[-1]} columns, a range of {len(self.low)}")
        inside = np.clip(x, self.low, self.high).astype(x.dtype, copy=False)
        return inside, np.any((inside != x)[..., self.varying], axis=-1)

    def outside(self, x: np.ndarray, names: list[str] | tuple[str, ...]) -> str:
        """The varying columns of ``x`` outside the range, as 'name value > high' (the most extreme
        value of each), for a warning."""
        x = np.asarray(x, np.float64)
        parts = []
        for j, name in enumerate(names):
            if not self.varying[j]:
                continue
            hi, lo = x[:, j].max(), x[:, j].min()
            if hi > self.high[j]:
                parts.append(f"{name} {hi:g} > {self.high[j]:g}")
            if lo < self.low[j]:
                parts.append(f"{name} {lo:g} < {self.low[j]:g}")
        return ", ".join(parts)


def clip_warning(who: str, utt: str, rows: int, total: int, what: str, detail: str = "") -> str:
    """The one line a synthesis prints for a sentence whose inputs it clipped."""
    share = 100.0 * rows / max(total, 1)
    more = f" ({detail})" if detail else ""
    return (
        f"{who}: WARNING: {utt}: {rows} of {total} {what} ({share:.0f}%) have inputs outside the training "
        f"range{more}, clipped to it"
    )

"""The pairs one viewer is shown, drawn from their own seed (stored with the viewer, so the draw can
be reproduced): ``n_pairs`` sentences without replacement in random order, the system pairs of the
definition in turn, and the left/right sides balanced within the viewer (half of the trials put
the pair's first system on the left, in random places; an odd trial out is a coin flip). An
optional attention check puts the real recording beside one system, at a random place that is
not the first."""

from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass

from vsynth.abtest.definition import Definition

TEST, ATTENTION = "test", "attention"


@dataclass(frozen=True)
class Trial:
    position: int
    utt: str
    left: str  # system names (or the reference's)
    right: str
    kind: str  # TEST or ATTENTION


def viewer_seed(test_seed: int, viewer_number: int) -> int:
    """A viewer's seed from the test's seed and the viewer's number: distinct, stable, 63 bits."""
    digest = hashlib.sha256(f"vsynth-abtest:{test_seed}:{viewer_number}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def assign(d: Definition, seed: int, n_pairs: int = 20, attention: int = 0) -> list[Trial]:
    if n_pairs < 1:
        raise ValueError(f"n_pairs must be at least 1, got {n_pairs}")
    rng = random.Random(seed)
    utts = d.utts
    n = min(n_pairs, len(utts))
    chosen = rng.sample(utts, n)
    pairs = list(d.pairs)
    rng.shuffle(pairs)
    flips = [True] * (n // 2) + [False] * (n // 2) + ([rng.random() < 0.5] if n % 2 else [])
    rng.shuffle(flips)
    trials = []
    for k, utt in enumerate(chosen):
        a, b = pairs[k % len(pairs)]
        left, right = (b, a) if flips[k] else (a, b)
        trials.append((utt, left, right, TEST))
    if attention and d.has_reference:
        spare = [u for u in utts if u not in chosen] or utts
        for _ in range(attention):
            utt = rng.choice(spare)
            system = rng.choice(d.systems)
            left, right = (d.reference, system) if rng.random() < 0.5 else (system, d.reference)
            trials.insert(rng.randint(1, len(trials)), (utt, left, right, ATTENTION))
    return [Trial(k, *t) for k, t in enumerate(trials)]

"""The trials one viewer is shown, drawn from their own seed (stored with the viewer, so the draw
can be reproduced).

- A/B: ``n_pairs`` sentences without replacement in random order, the system pairs of the
  definition in turn, and the left/right sides balanced within the viewer (half of the trials put
  the pair's first system on the left, in random places; an odd trial out is a coin flip). An
  optional attention check puts the real recording beside one system, at a random place that is
  not the first.
- MOS (ACR with hidden reference): ``n_pairs`` sentences, each under every system and the real
  recording, one stimulus a trial, in random order with no sentence twice in a row.
- Intelligibility: ``n_pairs`` sentences, each seen once, in random order; sentence j of the
  definition gets the (condition, SNR) cell j + v (mod the cells) for viewer number v (a Latin
  square across viewers: any run of as many viewers as cells shows every sentence in every cell
  once, and a viewer who sees every sentence sees the cells equally often); attention checks
  are the real face in clean audio."""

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
    snr: float | str | None = None  # intelligibility: dB, or "clean"


def viewer_seed(test_seed: int, viewer_number: int) -> int:
    """A viewer's seed from the test's seed and the viewer's number: distinct, stable, 63 bits."""
    digest = hashlib.sha256(f"vsynth-abtest:{test_seed}:{viewer_number}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def assign(d: Definition, seed: int, n_pairs: int = 20, attention: int = 0, number: int | None = None) -> list[Trial]:
    if n_pairs < 1:
        raise ValueError(f"n_pairs must be at least 1, got {n_pairs}")
    if d.mode == "mos":
        return _assign_mos(d, seed, n_pairs)
    if d.mode == "intelligibility":
        return _assign_intelligibility(d, seed, n_pairs, attention, seed if number is None else number)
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


def _assign_mos(d: Definition, seed: int, n: int) -> list[Trial]:
    rng = random.Random(seed)
    chosen = rng.sample(d.utts, min(n, len(d.utts)))
    items = [(u, s) for u in chosen for s in [*d.systems, d.reference]]
    for _ in range(200):  # no sentence twice in a row (possible whenever two or more sentences)
        rng.shuffle(items)
        if len(chosen) < 2 or all(a[0] != b[0] for a, b in zip(items, items[1:])):
            break
    return [Trial(k, u, s, None, TEST) for k, (u, s) in enumerate(items)]


def _assign_intelligibility(d: Definition, seed: int, n: int, attention: int, number: int) -> list[Trial]:
    from vsynth.abtest.definition import CLEAN

    rng = random.Random(seed)
    cells = [(c, x) for c in d.conditions for x in d.snrs]
    utts = d.utts
    chosen = rng.sample(utts, min(n, len(utts)))
    offset = number % len(cells)
    index = {u: j for j, u in enumerate(utts)}  # a sentence's cell rotates with the viewer's number
    trials = [(u, *cells[(offset + index[u]) % len(cells)], TEST) for u in chosen]
    rng.shuffle(trials)
    spare = [u for u in utts if u not in chosen] or utts
    for _ in range(attention):
        trials.insert(rng.randint(1, len(trials)), (rng.choice(spare), d.reference, CLEAN, ATTENTION))
    return [Trial(k, u, c, None, kind, x) for k, (u, c, x, kind) in enumerate(trials)]

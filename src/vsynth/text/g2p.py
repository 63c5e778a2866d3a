"""Letter-to-sound for words that CMUdict lacks: a joint-sequence ("graphone") n-gram model trained on
CMUdict inside the recipe, after Bisani & Ney (2008) and Phonetisaurus (Novak et al. 2012).

1. Alignment. Every letter emits a *chunk* of zero, one or two phones (``x`` -> K S, silent ``e``
   -> nothing). The chunk probabilities p(chunk | letter) are learnt by EM over all pronunciations
   (forward-backward on the letter x phone lattice, numba), then each pronunciation is cut by Viterbi
   into one graphone (letter:chunk) per letter.
2. Model. An interpolated Kneser-Ney n-gram over the graphone sequences (``<s>`` ... ``</s>``).
3. Decoding. A beam search over the letters of the word: at each letter one of the graphones seen
   for it in training, scored by the n-gram; the best complete sequence's chunks are the phones.

Phones carry CMUdict's stress digits (``AH0``), so that stress reaches the syllabifier as it does for
dictionary words. Everything is trained offline from the ``cmudict`` package: nothing is downloaded.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np

from vsynth.text.lexicon import cmudict

WORD = re.compile(r"[a-z']*[a-z][a-z']*")  # the words the model spells: letters and apostrophes
EPS = "_"  # the empty chunk
BOS, EOS = "<s>", "</s>"


def spells_out(word: str, pron: list[str], letters: dict[str, list[str]]) -> bool:
    """Whether ``pron`` spells ``word`` letter by letter from its start (CMUdict's acronyms: fbi EH F
    B IY AY, nba EH N B IY EY): it begins with the names of the word's first two letters, the first a
    consonant (a vowel-initial word such as appeal AH P IY L would pass for a spelling)."""
    if len(word) < 2 or not word[:2].isalpha() or word[0] in "aeiou":
        return False
    plain = [p.rstrip("012") for p in pron]
    prefix = letters[word[0]] + letters[word[1]]
    return plain[: len(prefix)] == prefix


def cmudict_entries() -> dict[str, list[list[str]]]:
    """CMUdict's alphabetic words with their pronunciations in the dictionary's order (stressed),
    less the pronunciations that spell their word out (:func:`spells_out`: 220, and 160 words with no
    other): trained on them, the model spelt the first letters of an unknown word that starts as an
    acronym does (fnurk EH F EH N ER K); the front end spells the words it cannot pronounce itself."""

    d = cmudict()
    letters = {c: [p.rstrip("012") for p in d[c][0]] for c in "abcdefghijklmnopqrstuvwxyz"}
    out = {}
    for w, prons in d.items():
        if WORD.fullmatch(w):
            kept = [p for p in prons if not spells_out(w, p, letters)]
            if kept:
                out[w] = kept
    return out


def split_heldout(words: list[str], fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """(train, held-out) words: a seeded random ``fraction`` of the sorted word list is held out."""
    order = np.random.default_rng(seed).permutation(len(words))
    n = int(round(fraction * len(words)))
    held = {words[i] for i in order[:n]}
    return [w for w in words if w not in held], [w for w in words if w in held]


# --- alignment -------------------------------------------------------------------------------------


def _numba_em():
    from numba import njit

    @njit(cache=True)
    def lattice(table, letters, phones, num_phones):
        """Forward and backward log probabilities over (letters consumed, phones consumed)."""
        n, m = len(letters), len(phones)
        fw = np.full((n + 1, m + 1), -np.inf)
        bw = np.full((n + 1, m + 1), -np.inf)
        fw[0, 0] = 0.0
        for i in range(n):
            for j in range(m + 1):
                if fw[i, j] == -np.inf:
                    continue
                for k in range(3):
                    if j + k > m:
                        break
                    c = _chunk(phones, j, k, num_phones)
                    v = fw[i, j] + table[letters[i], c]
                    fw[i + 1, j + k] = np.logaddexp(fw[i + 1, j + k], v)
        bw[n, m] = 0.0
        for i in range(n - 1, -1, -1):
            for j in range(m, -1, -1):
                acc = -np.inf
                for k in range(3):
                    if j + k > m:
                        break
                    c = _chunk(phones, j, k, num_phones)
                    acc = np.logaddexp(acc, table[letters[i], c] + bw[i + 1, j + k])
                bw[i, j] = acc
        return fw, bw

    @njit(cache=True)
    def _chunk(phones, j, k, num_phones):
        if k == 0:
            return 0
        if k == 1:
            return 1 + phones[j]
        return 1 + num_phones + phones[j] * num_phones + phones[j + 1]

    @njit(cache=True)
    def em_pass(table, letters, lstart, phones, pstart, num_phones):
        counts = np.zeros_like(table)
        total = 0.0
        for w in range(len(lstart) - 1):
            ls, ps = letters[lstart[w] : lstart[w + 1]], phones[pstart[w] : pstart[w + 1]]
            fw, bw = lattice(table, ls, ps, num_phones)
            z = fw[len(ls), len(ps)]
            if z == -np.inf:
                continue
            total += z
            for i in range(len(ls)):
                for j in range(len(ps) + 1):
                    if fw[i, j] == -np.inf:
                        continue
                    for k in range(3):
                        if j + k > len(ps):
                            break
                        c = _chunk(ps, j, k, num_phones)
                        post = fw[i, j] + table[ls[i], c] + bw[i + 1, j + k] - z
                        if post > -30.0:
                            counts[ls[i], c] += np.exp(post)
        return counts, total

    @njit(cache=True)
    def viterbi(table, ls, ps, num_phones):
        n, m = len(ls), len(ps)
        best = np.full((n + 1, m + 1), -np.inf)
        back = np.zeros((n + 1, m + 1), dtype=np.int64)
        best[0, 0] = 0.0
        for i in range(n):
            for j in range(m + 1):
                if best[i, j] == -np.inf:
                    continue
                for k in range(3):
                    if j + k > m:
                        break
                    v = best[i, j] + table[ls[i], _chunk(ps, j, k, num_phones)]
                    if v > best[i + 1, j + k]:
                        best[i + 1, j + k] = v
                        back[i + 1, j + k] = k
        if best[n, m] == -np.inf:
            return np.zeros(0, dtype=np.int64)
        ks = np.zeros(n, dtype=np.int64)
        j = m
        for i in range(n, 0, -1):
            ks[i - 1] = back[i, j]
            j -= back[i, j]
        return ks

    return em_pass, viterbi


_EM = None


def align(pairs: list[tuple[str, list[str]]], iterations: int, log=print) -> list[list[tuple[str, str]]]:
    """Cut each (word, phones) pair into one (letter, chunk) graphone per letter; a chunk is ``_`` or
    up to two phones joined by ``|``. Pairs that cannot be cut (more than two phones a letter) are
    left out (an empty list in their place)."""
    global _EM
    if _EM is None:
        _EM = _numba_em()
    em_pass, viterbi = _EM
    alphabet = sorted({ch for w, _ in pairs for ch in w})
    phone_set = sorted({p for _, pron in pairs for p in pron})
    li = {c: i for i, c in enumerate(alphabet)}
    pi = {p: i for i, p in enumerate(phone_set)}
    n_ph = len(phone_set)
    letters = np.array([li[c] for w, _ in pairs for c in w], dtype=np.int64)
    phones = np.array([pi[p] for _, pron in pairs for p in pron], dtype=np.int64)
    lstart = np.cumsum([0] + [len(w) for w, _ in pairs]).astype(np.int64)
    pstart = np.cumsum([0] + [len(p) for _, p in pairs]).astype(np.int64)
    # Start: one phone a letter likeliest, then an empty chunk, then a pair.
    prior = np.concatenate([[0.3], np.ones(n_ph), np.full(n_ph * n_ph, 0.02)])
    table = np.log(np.tile(prior / prior.sum(), (len(alphabet), 1)))
    for it in range(iterations):
        counts, total = em_pass(table, letters, lstart, phones, pstart, n_ph)
        counts += 1e-6
        table = np.log(counts / counts.sum(axis=1, keepdims=True))
        log(f"g2p: alignment EM iteration {it + 1}: log-likelihood per pronunciation {total / len(pairs):.3f}")

    def chunk_name(ps, j, k):
        return EPS if k == 0 else "|".join(phone_set[p] for p in ps[j : j + k])

    out = []
    for w in range(len(pairs)):
        ls, ps = letters[lstart[w] : lstart[w + 1]], phones[pstart[w] : pstart[w + 1]]
        ks = viterbi(table, ls, ps, n_ph)
        if len(ks) == 0:
            out.append([])
            continue
        seq, j = [], 0
        for i, k in enumerate(ks):
            seq.append((pairs[w][0][i], chunk_name(ps, j, int(k))))
            j += int(k)
        out.append(seq)
    return out


# --- the n-gram model ---------------------------------------------------------------------------


@dataclass
class G2PModel:
    order: int
    vocab: list[str]  # graphone symbols "letter:chunk", then <s>, </s>
    # per order k (1..order): {history (tuple of ids, length k-1): {token id: adjusted count}}
    counts: list[dict[tuple, dict[int, float]]]
    discounts: list[float]
    beam: int
    by_letter: dict[str, list[int]]  # graphone ids seen for each letter

    def __post_init__(self):
        self.index = {s: i for i, s in enumerate(self.vocab)}
        self.bos, self.eos = self.index[BOS], self.index[EOS]
        self._totals = [{h: (sum(d.values()), len(d)) for h, d in level.items()} for level in self.counts]
        self._cache: dict[tuple, float] = {}

    def prob(self, history: tuple, token: int) -> float:
        """Interpolated Kneser-Ney probability of ``token`` after ``history`` (longest first)."""
        key = (history, token)
        p = self._cache.get(key)
        if p is not None:
            return p
        k = len(history) + 1
        if k == 1:
            level, (total, _) = self.counts[0][()], self._totals[0][()]
            p = (level.get(token, 0.0) + 1.0) / (total + len(self.vocab))  # add-one floor: every graphone
        else:
            lower = self.prob(history[1:], token)
            tot = self._totals[k - 1].get(history)
            if tot is None:
                p = lower
            else:
                d = self.discounts[k - 1]
                c = self.counts[k - 1][history].get(token, 0.0)
                p = max(c - d, 0.0) / tot[0] + d * tot[1] / tot[0] * lower
        if len(self._cache) < 2_000_000:
            self._cache[key] = p
        return p

    def pronounce(self, word: str) -> list[str]:
        """The best pronunciation (stressed ARPAbet) of an alphabetic word."""
        word = word.lower()
        if not WORD.fullmatch(word):
            raise ValueError(f"g2p: '{word}' is not a word of letters and apostrophes")
        n = self.order - 1
        # A hypothesis: (score, n-gram state, graphones, whether it has a phone yet); a word is never silent.
        beams: list[tuple[float, tuple, tuple, bool]] = [(0.0, (self.bos,) * n, (), False)]
        for ch in word:
            cands = self.by_letter.get(ch)
            if not cands:
                raise ValueError(f"g2p: letter '{ch}' of '{word}' never seen in training")
            grown = []
            for score, hist, seq, voiced in beams:
                for g in cands:
                    grown.append(
                        (
                            score + math.log(self.prob(hist, g)),
                            (hist + (g,))[-n:] if n else (),
                            seq + (g,),
                            voiced or not self.vocab[g].endswith(":" + EPS),
                        )
                    )
            grown.sort(key=lambda t: -t[0])
            beams = _unique(grown, self.beam)
        final = [b for b in beams if b[3]]
        if not final:
            raise ValueError(f"g2p: no pronunciation with a phone for '{word}'")
        best = max(final, key=lambda t: t[0] + math.log(self.prob(t[1], self.eos)))
        phones = []
        for g in best[2]:
            chunk = self.vocab[g].split(":", 1)[1]
            if chunk != EPS:
                phones += chunk.split("|")
        return phones

    def save(self, path) -> None:
        """An npz: the settings as JSON, and per order the n-grams as one int array (history ids, then
        the token id) and their counts."""
        arrays = {}
        for k, level in enumerate(self.counts, 1):
            rows = [h + (t,) for h, d in level.items() for t in d]
            arrays[f"grams{k}"] = np.array(rows, dtype=np.int32).reshape(len(rows), k)
            arrays[f"counts{k}"] = np.array([c for d in level.values() for c in d.values()], dtype=np.float32)
        meta = {
            "order": self.order,
            "vocab": self.vocab,
            "discounts": self.discounts,
            "beam": self.beam,
            "by_letter": self.by_letter,
        }
        with open(path, "wb") as f:
            np.savez_compressed(f, meta=np.array(json.dumps(meta)), **arrays)


def _unique(hyps, beam):
    """The ``beam`` best hypotheses, one per n-gram state and voicing (the others can never overtake it)."""
    seen, out = set(), []
    for h in hyps:
        if (h[1], h[3]) in seen:
            continue
        seen.add((h[1], h[3]))
        out.append(h)
        if len(out) == beam:
            break
    return out


def load_g2p(path) -> G2PModel:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        counts = []
        for k in range(1, meta["order"] + 1):
            level: dict[tuple, dict[int, float]] = defaultdict(dict)
            for row, c in zip(z[f"grams{k}"].tolist(), z[f"counts{k}"].tolist()):
                level[tuple(row[:-1])][row[-1]] = c
            counts.append(dict(level))
    return G2PModel(meta["order"], meta["vocab"], counts, meta["discounts"], meta["beam"], meta["by_letter"])


def train_g2p(
    entries: dict[str, list[list[str]]], order: int, iterations: int, beam: int, min_count: int, log=print
) -> G2PModel:
    """Align every pronunciation of ``entries`` and count interpolated Kneser-Ney graphone n-grams."""
    pairs = [(w, pron) for w in sorted(entries) for pron in entries[w]]
    seqs = [s for s in align(pairs, iterations, log) if s]
    log(f"g2p: {len(seqs)} of {len(pairs)} pronunciations aligned, one graphone a letter")
    unit_counts = Counter(f"{ch}:{chunk}" for s in seqs for ch, chunk in s)
    vocab = sorted(unit_counts) + [BOS, EOS]
    index = {s: i for i, s in enumerate(vocab)}
    # The graphones a letter may spell at decoding: those seen at least min_count times (else its likeliest).
    by_letter: dict[str, list[int]] = defaultdict(list)
    for unit in sorted(unit_counts, key=lambda u: (-unit_counts[u], u)):
        by_letter[unit.split(":", 1)[0]].append(index[unit])
    by_letter = {ch: [i for i in ids if unit_counts[vocab[i]] >= min_count] or ids[:1] for ch, ids in by_letter.items()}
    n = order - 1
    raw: Counter = Counter()
    for s in seqs:
        toks = [index[BOS]] * n + [index[f"{ch}:{chunk}"] for ch, chunk in s] + [index[EOS]]
        for i in range(n, len(toks)):
            raw[tuple(toks[i - n : i + 1])] += 1
    # Highest order: raw counts; each lower order: continuation counts (distinct left extensions).
    levels: list[dict[tuple, dict[int, float]]] = [dict() for _ in range(order)]
    grams = raw
    for k in range(order, 0, -1):
        level: dict[tuple, dict[int, float]] = defaultdict(dict)
        for g, c in grams.items():
            level[g[:-1]][g[-1]] = float(c)
        levels[k - 1] = dict(level)
        if k > 1:
            cont: Counter = Counter()
            for g in grams:
                cont[g[1:]] += 1
            grams = cont
    discounts = [0.0]
    for k in range(2, order + 1):
        c = Counter(v for d in levels[k - 1].values() for v in d.values())
        n1, n2 = c.get(1.0, 0), c.get(2.0, 0)
        discounts.append(n1 / (n1 + 2 * n2) if n1 + n2 else 0.5)
    log(
        f"g2p: {len(vocab) - 2} graphones, "
        f"{sum(len(d) for lv in levels for d in lv.values())} n-grams of order <= {order}"
    )
    return G2PModel(order, vocab, levels, discounts, beam, by_letter)


# --- evaluation ----------------------------------------------------------------------------------


def edit_distance(a: list[str], b: list[str]) -> int:
    prev = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, y in enumerate(b, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (x != y))
        prev = cur
    return prev[-1]


def _strip(pron: list[str]) -> list[str]:
    return [p.rstrip("012") for p in pron]


def evaluate(model: G2PModel, entries: dict[str, list[list[str]]], words: list[str], jobs: int = 1) -> dict:
    """Word and phone error rates on ``words``, with and without stress. A word is right when it
    matches any of its CMUdict pronunciations; its phone errors are counted against the closest one
    (edit distance over that reference's length), as is usual for CMUdict."""
    out = {}
    hyps = pronounce_many(model, words, jobs)
    for name, f in (("stressless", _strip), ("stressed", lambda p: p)):
        wrong = errs = length = 0
        for w in words:
            hyp = f(hyps[w])
            best = min((edit_distance(hyp, f(r)), len(r)) for r in entries[w])
            wrong += best[0] > 0
            errs += best[0]
            length += best[1]
        out[name] = {"wer": wrong / len(words), "per": errs / length}
    out["words"] = len(words)
    return out


# --- settings and the stage's driver --------------------------------------------------------------


@dataclass
class G2PConfig:
    """conf/g2p.yaml states and documents every value."""

    RANGES = {
        "order": "[1, inf)", "iterations": "[1, inf)", "beam": "[1, inf)", "min_count": "[1, inf)",
        "heldout": "[0, 1)", "eval_words": "[0, inf)", "max_words": "[0, inf)", "seed": "[0, inf)",
    }

    order: int  # graphone n-gram order
    iterations: int  # alignment EM iterations
    beam: int  # decoding beam (hypotheses kept per letter)
    min_count: int  # graphones seen fewer times are not proposed at decoding
    heldout: float  # fraction of CMUdict's words held out of training, for the error rates
    eval_words: int  # held-out words scored (0: all)
    max_words: int  # training words (0: all; tests use a few thousand)
    seed: int


def load_g2p_config(path) -> G2PConfig:
    from vsynth.utils.config import load_dataclass

    config = load_dataclass(G2PConfig, path)
    if config.order < 1 or config.beam < 1 or not 0 < config.heldout < 1:
        raise ValueError(f"{path}: need order >= 1, beam >= 1 and 0 < heldout < 1")
    return config


_POOL_MODEL: G2PModel | None = None


def _pronounce_all(words: list[str]) -> list[list[str]]:
    return [_POOL_MODEL.pronounce(w) for w in words]


def pronounce_many(model: G2PModel, words: list[str], jobs: int) -> dict[str, list[str]]:
    """Pronunciations of many words, in ``jobs`` forked processes (the same result as one)."""
    global _POOL_MODEL
    if jobs <= 1 or len(words) < 100:
        return {w: model.pronounce(w) for w in words}
    import multiprocessing

    _POOL_MODEL = model
    chunks = [words[i::jobs] for i in range(jobs)]
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        results = pool.map(_pronounce_all, chunks)
    _POOL_MODEL = None
    out = {}
    for chunk, prons in zip(chunks, results):
        out.update(zip(chunk, prons))
    return out

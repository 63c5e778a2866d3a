"""Stage 10: train the letter-to-sound model on CMUdict and score it on held-out words.

Writes <out>/g2p.npz (the model), <out>/heldout.txt (the held-out words, never seen in training),
<out>/scores.json and <out>/report.md (word and phone error rates, with and without stress), and
<out>/examples.txt (held-out words with the model's and CMUdict's pronunciations)."""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vsynth.text.g2p import cmudict_entries, evaluate, load_g2p_config, pronounce_many, split_heldout, train_g2p
from vsynth.utils.fileio import atomic_path, atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", required=True, help="conf/g2p.yaml")
    parser.add_argument("--jobs", type=int, default=1, help="processes scoring the held-out words")
    parser.add_argument("out_dir")
    return parser


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    config = load_g2p_config(args.config)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    entries = cmudict_entries()
    train_words, heldout = split_heldout(sorted(entries), config.heldout, config.seed)
    if config.max_words and config.max_words < len(train_words):
        keep = np.random.default_rng(config.seed + 1).permutation(len(train_words))[: config.max_words]
        train_words = sorted(train_words[i] for i in keep)
    scored = heldout[: config.eval_words] if config.eval_words else heldout
    log(f"g2p: CMUdict: {len(entries)} words; {len(train_words)} train, {len(heldout)} held out, {len(scored)} scored")
    model = train_g2p(
        {w: entries[w] for w in train_words}, config.order, config.iterations, config.beam, config.min_count, log
    )
    t_train = time.time() - t0
    t1 = time.time()
    scores = evaluate(model, entries, scored, args.jobs)
    t_eval = time.time() - t1
    scores.update(
        {
            "train_words": len(train_words),
            "order": config.order,
            "train_s": t_train,
            "eval_s": t_eval,
            "words_per_s": len(scored) / t_eval * args.jobs,
        }
    )
    with atomic_path(out / "g2p.npz") as tmp:
        model.save(tmp)
    with atomic_write(out / "heldout.txt") as f:
        f.writelines(f"{w}\n" for w in heldout)
    sample = scored[:: max(1, len(scored) // 40)][:40]
    hyps = pronounce_many(model, sample, 1)
    with atomic_write(out / "examples.txt") as f:
        for w in sample:
            mark = "ok " if any(hyps[w] == r for r in entries[w]) else "ERR"
            f.write(f"{mark} {w:<20} {' '.join(hyps[w]):<40} | {' / '.join(' '.join(r) for r in entries[w])}\n")

    with atomic_write(out / "scores.json") as f:
        json.dump(scores, f, indent=1)
    s, st = scores["stressless"], scores["stressed"]
    lines = [
        "# Letter-to-sound: joint-sequence (graphone) n-gram trained on CMUdict",
        "",
        f"Order {config.order}, beam {config.beam}; {len(train_words)} training words; scored on {scores['words']} "
        f"held-out CMUdict words the model never saw (a seeded {config.heldout:.0%} of the dictionary). "
        "A word is right when it matches any of its CMUdict pronunciations; phone errors (substitutions, "
        "insertions, deletions) are counted against the closest one.",
        "",
        "| phones | word error rate | phone error rate |",
        "|---|---|---|",
        f"| without stress (the 39 phones the recipe uses) | {s['wer']:.1%} | {s['per']:.1%} |",
        f"| with CMUdict's stress marks | {st['wer']:.1%} | {st['per']:.1%} |",
        "",
        f"Training {t_train:.0f} s; scoring {scores['words_per_s']:.0f} words/s per process.",
        "",
    ]
    with atomic_write(out / "report.md") as f:
        f.write("\n".join(lines))
    print(
        f"g2p: held-out WER {s['wer']:.1%}, PER {s['per']:.1%} (stressless); "
        f"{st['wer']:.1%}, {st['per']:.1%} (stressed)"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

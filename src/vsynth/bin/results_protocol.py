"""The protocol a results table opens with, as JSON on stdout: corpus and speaker, utterances per
set, the network and its training, and where the phone timings come from."""

import argparse
import json
import sys
from pathlib import Path

from vsynth.corpus.info import NAMES, load


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--corpus", required=True)
    parser.add_argument("--speaker", required=True)
    parser.add_argument("--dnn-conf", required=True)
    parser.add_argument("--phone-timings", default="forced alignment of each test utterance's audio (stage 1)")
    parser.add_argument("--gv-weight", type=float, help="stage 9's MLPG with global variance, at this weight")
    parser.add_argument("--systems", help="the table of syntheses: its sequence models are described too")
    parser.add_argument("--corpus-info", help="stage 0's record of the corpus (data/corpus.json): root, split, video")
    parser.add_argument("sets", nargs="+", help="name=<data-dir>")
    return parser


def main(argv=None) -> int:
    from vsynth.dnn.train import load_dnn_config

    args = get_parser().parse_args(argv)
    c = load_dnn_config(args.dnn_conf)
    counts = {}
    for item in args.sets:
        name, _, d = item.partition("=")
        counts[name] = sum(1 for line in (Path(d) / "utt2spk").read_text().splitlines() if line.strip())

    protocol = {
        "corpus": NAMES.get(args.corpus, args.corpus),
        "speaker": args.speaker,
        "utterances": counts,
        "network": (
            f"{c.hidden_layers} x {c.hidden_units} tanh, dropout {c.dropout}, SGD lr {c.learning_rate} momentum "
            f"{c.momentum}, batch {c.batch_size}, at most {c.max_epochs} epochs with early stopping on dev "
            f"(patience {c.patience}); {args.dnn_conf}"
        ),
        "phone_timings": args.phone_timings,
        "generation": (
            f"MLPG with global variance (Toda & Tokuda 2007), GV weight {args.gv_weight:g}"
            if args.gv_weight is not None
            else "MLPG (Tokuda et al. 2000), the variances of the training outputs, no global variance"
        ),
    }
    if args.systems:
        from vsynth.acoustic.model import describe_acoustic
        from vsynth.dnn.seqconfig import describe, load_seq_config
        from vsynth.systems import read_systems

        seq, acoustic = {}, {}
        for row in read_systems(args.systems):
            if row.family == "acoustic":
                if row.config not in acoustic:
                    acoustic[row.config] = f"{row.model}: {describe_acoustic(row.config)}; {row.config}"
            elif not row.is_seed_model and row.config not in seq:
                seq[row.config] = f"{row.model}: {describe(load_seq_config(row.config))}; {row.config}"
        if seq:
            protocol["sequence_models"] = list(seq.values())
        if acoustic:
            protocol["acoustic_models"] = list(acoustic.values())
    info = load(args.corpus_info) if args.corpus_info else None
    if info:
        protocol.update(root=info.get("root", ""), split=info.get("split", ""), video=info["video"])
        if info.get("phone_timings", "").startswith("shipped"):
            protocol["phone_timings"] = "shipped with the corpus (its alignments of each test utterance)"
    json.dump(protocol, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

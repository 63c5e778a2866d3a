"""The embedded synthetic talking-face corpus: plan it, render it, preview it.

synthetic_corpus plan   [--config conf/synthetic.yaml] [--num-utts N] [--seed S] [--frame-rate F] <corpus-dir>
synthetic_corpus render [--utt-list FILE] <corpus-dir>
synthetic_corpus preview <corpus-dir> <png>
"""

import argparse
import sys

from vsynth.synthetic.corpus import load_config, plan_corpus, render_corpus, write_preview
from vsynth.synthetic.text import SyntheticConfigError


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="write config.yaml, text, phones.ctm, words.ctm and the split lists")
    plan.add_argument("--config", help="YAML settings (see conf/synthetic.yaml)")
    plan.add_argument("--num-utts", type=int, help="number of utterances")
    plan.add_argument("--seed", type=int, help="seed of the corpus")
    plan.add_argument("--frame-rate", type=float, help="video frames per second")
    plan.add_argument("corpus_dir")
    render = sub.add_parser("render", help="render videos, landmarks, articulation and .pts files")
    render.add_argument("--utt-list", help="render only these utterances (default: all)")
    render.add_argument("corpus_dir")
    preview = sub.add_parser("preview", help="a PNG of sample frames without and with landmarks")
    preview.add_argument("--num-utts", type=int, default=4)
    preview.add_argument("--frames-per-utt", type=int, default=4)
    preview.add_argument("corpus_dir")
    preview.add_argument("png")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        if args.command == "plan":
            config = load_config(args.config, num_utts=args.num_utts, seed=args.seed, frame_rate=args.frame_rate)
            utts = plan_corpus(config, args.corpus_dir)
            print(f"synthetic_corpus: planned {len(utts)} utterances in {args.corpus_dir}")
        elif args.command == "render":
            utts = None
            if args.utt_list:
                with open(args.utt_list, encoding="utf-8") as f:
                    utts = [line.split()[0] for line in f if line.strip()]
            n = render_corpus(args.corpus_dir, utts)
            print(f"synthetic_corpus: rendered {n} utterances in {args.corpus_dir}")
        else:
            write_preview(args.corpus_dir, args.png, args.num_utts, args.frames_per_utt)
            print(f"synthetic_corpus: wrote {args.png}")
    except SyntheticConfigError as e:
        print(f"synthetic_corpus: ERROR: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

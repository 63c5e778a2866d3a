"""Scan a corpus in the generic layout (vsynth.corpus.generic): video.scp, text, utt2spk, spk2utt and
the shipped alignments (words.ctm, phones.ctm) of every usable utterance, plus the split lists."""

import argparse
import json
import sys
from pathlib import Path

from vsynth.corpus.generic import CorpusError, prepare_generic
from vsynth.utils.fileio import atomic_write


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speaker", required=True, help="speaker id, the prefix of every utterance id")
    parser.add_argument("--test-list", default="", help="file of test ids (file or utterance ids), one per line")
    parser.add_argument("--dev-list", default="", help="file of dev ids; default: a seeded fraction of the rest")
    parser.add_argument("--test-fraction", type=float, default=0.1, help="share of the utterances for test (no list)")
    parser.add_argument("--dev-fraction", type=float, default=0.1, help="share of the utterances for dev")
    parser.add_argument("--seed", type=int, default=0, help="seed of the split")
    parser.add_argument("root", help="corpus directory: <id>.mp4 + <id>.txt [+ <id>.TextGrid]")
    parser.add_argument("out_dir", help="output dir, e.g. data/local/generic")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    for name, value in (("test fraction", args.test_fraction), ("dev fraction", args.dev_fraction)):
        if not 0 <= value < 1:
            print(f"generic_prepare: ERROR: the {name} must be in [0, 1), got {value}", file=sys.stderr)
            return 1
    try:
        good, bad, summary = prepare_generic(
            args.root,
            args.out_dir,
            args.speaker,
            args.test_list or None,
            args.dev_list or None,
            args.test_fraction,
            args.dev_fraction,
            args.seed,
        )
    except (FileNotFoundError, CorpusError) as e:
        print(f"generic_prepare: ERROR: {e}", file=sys.stderr)
        return 1
    for utt, reason in bad:
        print(f"generic_prepare: WARNING: skipping {utt}: {reason}", file=sys.stderr)
    if good:
        from vsynth.media import MediaError, probe_video

        first = Path(args.out_dir) / "all/video.scp"
        video = first.read_text(encoding="utf-8").split("\n", 1)[0].split(maxsplit=1)[1]
        try:
            info = probe_video(video, decode=False)
        except MediaError as e:
            print(f"generic_prepare: ERROR: {e}", file=sys.stderr)
            return 1
        summary["audio"] = info.has_audio
        summary["frame_rate"] = round(info.frame_rate, 3)
        summary["size"] = f"{info.width}x{info.height}"
    summary["speaker"] = args.speaker
    with atomic_write(Path(args.out_dir) / "summary.json") as f:
        json.dump(summary, f, indent=2, sort_keys=True)
        f.write("\n")
    split = summary["split"]
    with atomic_write(Path(args.out_dir) / "split") as f:
        f.write(f"test: {split['test']}; dev: {split['dev']}\n")
    print(
        f"generic_prepare: {len(good)} utterances prepared, {len(bad)} skipped; alignments shipped: "
        + ", ".join(f"{k} {v}" for k, v in summary["alignments"].items())
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

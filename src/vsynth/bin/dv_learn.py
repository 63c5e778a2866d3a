"""Stage 4: learn dynamic visemes from the training set's AAM trajectories and label every given
data dir with them (<data>/dv.ctm). Writes <exp>/{dv_model.npz,inventory.json,report.md,montage.png}."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from vsynth.data.ctm import read_ctm, write_ctm  # noqa: E402
from vsynth.data.datadir import (  # noqa: E402
    feat_dim,
    read_frame_rate,
    write_frame_rate,  # noqa: E402
)
from vsynth.dv.learn import label_utterances, learn_dvs, load_dv_config, load_dv_model  # noqa: E402
from vsynth.utils.kaldi_io import load_scp  # noqa: E402


def _feats(data: Path) -> tuple[dict, float]:
    return load_scp(data / "feats.scp", dim=feat_dim(data)), read_frame_rate(data)

def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", required=True, help="DV settings, e.g. conf/dv.yaml")
    parser.add_argument("--aam", help="aam.npz, to draw the montage")
    parser.add_argument("--jobs", type=int, default=1, help="k-means restarts run in parallel (same result)")
    parser.add_argument("--label", nargs="*", default=[], help="more data dirs to label (dev, test)")
    parser.add_argument("--label-only", action="store_true",
                        help="learn nothing: label the --label dirs with the DV model of exp_dir (train_dir unused)")
    parser.add_argument("train_dir")
    parser.add_argument("exp_dir")
    return parser

def _label_dirs(dirs: list[str], exp: Path, config, rate: float) -> int:
    """Write each data dir's dv.ctm with the DV model of ``exp`` (its DVs at ``rate``)."""
    model = load_dv_model(exp / "dv_model.npz")
    for d in map(Path, dirs):
        feats, other = _feats(d)
        if other != rate:
            print(f"dv_learn: ERROR: {d} is at {other:g} fps, the DVs of {exp} at {rate:g}", file=sys.stderr)
            return 1
        write_ctm(d / "dv.ctm", label_utterances(feats, model, config, rate))
        print(f"dv_learn: labelled {len(feats)} utterances of {d} with {exp}/dv_model.npz")
    return 0


def _label(args, config) -> int:
    """New data dirs labelled with a trained DV model (steps/dv_label.sh); the model is not touched."""
    exp = Path(args.exp_dir)
    if not (exp / "dv_model.npz").is_file():
        print(f"dv_learn: ERROR: {exp}/dv_model.npz: no DV model (stage 4 learns it)", file=sys.stderr)
        return 1
    return _label_dirs(args.label, exp, config, read_frame_rate(exp))


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    config = load_dv_config(args.config)
    if args.label_only:
        return _label(args, config)
    train = Path(args.train_dir)
    for f in ("feats.scp", "frame_rate", "phones.ctm"):
        if not (train / f).is_file():
            print(f"dv_learn: ERROR: expected file {train / f} (stages 1 and 3)", file=sys.stderr)
            return 1
    feats, rate = _feats(train)
    aam = None
    if args.aam:
        from vsynth.aam.model import AAM

        aam = AAM.load(args.aam)
    try:
        _, ctm, stats = learn_dvs(feats, read_ctm(train / "phones.ctm"), config, rate, args.exp_dir, aam, args.jobs)
    except ValueError as e:
        print(f"dv_learn: ERROR: {e}", file=sys.stderr)
        return 1
    write_ctm(train / "dv.ctm", ctm)
    write_frame_rate(args.exp_dir, rate)  # the DVs' stream rate, for the stages that start from labels
    print(
        f"dv_learn: {stats['gestures']} gestures ({stats['gestures_per_second']:.2f}/s, mean "
        f"{stats['mean_frames']:.1f} frames) in {config.num_classes} DVs; sizes {stats['cluster_size']}"
    )
    return _label_dirs(args.label, Path(args.exp_dir), config, rate)


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

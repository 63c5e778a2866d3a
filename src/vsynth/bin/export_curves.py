"""Animation-curve export (src/vsynth/animation.py): any AAM trajectory as landmarks, mouth curves and
a Rhubarb viseme track, in CSV, JSON and Rhubarb's TSV, at a chosen frame rate.

  export_curves shapes <data-dir> <aam-model-dir> <shapes.json>
      the mouth-shape prototypes from a training set's tracked frames (<data-dir>/feats.scp) at the
      centres of its aligned phones (<data-dir>/phones.ctm)
  export_curves export [--fps 30] [--min-cue 0.06] [--utts a,b] [--name N] [--reference-scp scp
                       --plot-utt U] [--shapes-from <data-dir>] <feats-scp> <aam-model-dir> <shapes.json> <out-dir>
      (--shapes-from: build <shapes.json> from that training set first, as "shapes" does)
      -> <out>/<utt>.{csv,json,rhubarb.tsv}; with --reference-scp also <out>/reference/ and
         <out>/<plot-utt>_lip_opening.png (this system's lip opening against the reference's)
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.animation import RHUBARB, AnimationError, export_utterance, plot_opening, write_exports
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import read_frame_rate, stream_rate
from vsynth.exports import mouth_model
from vsynth.scoring.score import landmarks
from vsynth.utils.fileio import atomic_write
from vsynth.utils.kaldi_io import iter_scp, load_scp


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("shapes")
    s.add_argument("--rate", type=float, help="frame rate of the AAM streams (default: the data dir's)")
    s.add_argument("data_dir")
    s.add_argument("aam_dir")
    s.add_argument("shapes_json")
    e = sub.add_parser("export")
    e.add_argument("--fps", type=float, default=30.0, help="frame rate of the exported curves (24, 25, 30, 60...)")
    e.add_argument("--rate", type=float, help="frame rate of the AAM streams (default: the frame_rate beside each scp)")
    e.add_argument("--min-cue", type=float, default=0.06, help="seconds: shorter viseme cues join a neighbour")
    e.add_argument("--utts", default="", help="comma-separated utterances (default: all)")
    e.add_argument("--name", default="synthesis", help="the system's name in the plot")
    e.add_argument("--reference-scp", default="", help="the reference AAM streams, exported alike and plotted")
    e.add_argument("--plot-utt", default="", help="the utterance plotted (default: the first)")
    e.add_argument("--shapes-from", default="", help="a training data dir: build shapes_json from it first")
    e.add_argument("feats_scp")
    e.add_argument("aam_dir")
    e.add_argument("shapes_json")
    e.add_argument("out_dir")
    return parser


def _decoder(aam_dir: str):
    """(to_points, neutral shape, length unit in px, its name) of a model dir's AAM and speaker
    background: the inter-ocular distance dlib measured, or (where dlib found no face, as on the
    synthetic corpus) the neutral mouth width."""
    from vsynth.aam.background import load_background
    from vsynth.aam.model import AAM

    model = AAM.load(Path(aam_dir) / "aam.npz")
    _, info = load_background(aam_dir)
    pose = np.array(info["pose"])
    neutral = np.asarray(info["shape"], float)
    iod = info.get("inter_ocular_px")
    if iod:
        unit = (float(iod), "IOD")
    else:
        unit = (float(np.linalg.norm(neutral[0] - neutral[6])), "mouth widths at rest (no IOD in background.json)")
    return (lambda c: landmarks(model, c, pose)), neutral, unit


def cmd_shapes(args) -> int:
    build_shapes(args.data_dir, args.aam_dir, args.shapes_json, args.rate or read_frame_rate(args.data_dir))
    return 0


def build_shapes(data_dir: str, aam_dir: str, shapes_json: str, rate: float) -> None:
    """The mouth-shape prototypes of a training set (its tracked frames at its phones' centres)."""

    to_points, neutral, (iod, _) = _decoder(aam_dir)
    phones = read_ctm(Path(data_dir) / "phones.ctm")
    utterances = [(to_points(np.asarray(feats)), phones.get(utt, [])) for utt, feats in
                  iter_scp(Path(data_dir) / "feats.scp")]
    protos = mouth_model(utterances, neutral, iod, rate)
    protos["source"] = {"data_dir": data_dir, "aam_dir": aam_dir}
    with atomic_write(shapes_json) as f:
        json.dump(protos, f, indent=1)
    counts = ", ".join(f"{s} {v['count']}" for s, v in protos["shapes"].items())
    sigma = np.mean(protos["sigma_px"])
    print(f"export_curves: mouth shapes from {data_dir} ({counts}); sigma {sigma:.2f} px on average")
    err = protos["arkit"]["error"]
    if err["held_back"]:
        h = err["held_back"]
        print(f"export_curves: ARKit map: landmarks back from the weights {100 * h['mean_iod']:.2f}% IOD "
              f"({h['mean_px']:.2f} px; 95th percentile {100 * h['p95_iod']:.2f}%) on {h['frames']} frames of "
              f"{err['held_back_utterances']} held-back utterances (the rest shape alone: "
              f"{100 * h['rest_shape_iod']:.2f}%)")
    for s in protos["missing"]:
        print(f"export_curves: WARNING: no training phone of mouth shape {s} ({' '.join(RHUBARB[s])}): "
              "its weight is 0 in every frame", file=sys.stderr)


def cmd_export(args) -> int:
    if args.fps <= 0 or args.min_cue < 0:
        raise AnimationError(f"--fps must be positive and --min-cue not negative, got {args.fps} and {args.min_cue}")

    if args.shapes_from:
        build_shapes(args.shapes_from, args.aam_dir, args.shapes_json, args.rate or read_frame_rate(args.shapes_from))
    rate = args.rate or stream_rate(args.feats_scp)
    ref_rate = args.rate or (stream_rate(args.reference_scp) if args.reference_scp else rate)
    to_points, neutral, (iod, unit) = _decoder(args.aam_dir)
    protos = json.loads(Path(args.shapes_json).read_text())
    streams = load_scp(args.feats_scp)
    utts = [u for u in args.utts.split(",") if u] or sorted(streams)
    missing = [u for u in utts if u not in streams]
    if missing:
        raise AnimationError(f"{args.feats_scp}: no utterance(s) {' '.join(missing[:5])}")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    docs = {}
    for utt in utts:
        docs[utt] = export_utterance(utt, streams[utt], rate, args.fps, to_points, neutral, iod, protos,
                                     args.min_cue, unit)
        write_exports(docs[utt], out)
    print(f"export_curves: {len(utts)} utterances at {args.fps:g} fps -> {out}/<utt>.{{csv,json,rhubarb.tsv}}")
    if args.reference_scp:
        refs = load_scp(args.reference_scp)
        plot_utt = args.plot_utt or utts[0]
        if plot_utt not in refs or plot_utt not in docs:
            raise AnimationError(f"{args.reference_scp}: no utterance {plot_utt} to plot")
        ref = export_utterance(plot_utt, refs[plot_utt], ref_rate, args.fps, to_points, neutral, iod, protos,
                               args.min_cue, unit)
        (out / "reference").mkdir(exist_ok=True)
        write_exports(ref, out / "reference")
        png = out / f"{plot_utt}_lip_opening.png"
        plot_opening({"reference": ref, args.name: docs[plot_utt]}, png)
        a, b = np.array(ref["curves"]["lip_opening"]), np.array(docs[plot_utt]["curves"]["lip_opening"])
        n = min(len(a), len(b))
        r = np.corrcoef(a[:n], b[:n])[0, 1] if a[:n].std() > 0 and b[:n].std() > 0 else 0.0
        print(f"export_curves: {plot_utt}: lip opening against the reference's: correlation {r:.3f} -> {png}")
    return 0


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    return cmd_shapes(args) if args.command == "shapes" else cmd_export(args)


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Study (not a test; docs/fidelity.md, issue 41): the shipped closure filter (src/vsynth/aam/closures.py)
over its settings, on a system's syntheses of dev and test, the choice made on dev. The gate is fitted
once on data/train (as steps/train_dnn.sh does); each setting of threshold, weight, width and commit
is applied to the raw syntheses (``--raw``: a synth dir written without the filter, e.g. by
``python -m vsynth.bin.dnn_synth`` without --closures) and scored against the track. Run in a
finished recipe dir:
  python tests/bench/closure_commit.py --raw <dir with dev/feats.scp and test/feats.scp>
Prints per setting (``--positions centre learnt``: the blend at the phone's centre, or where in such
a phone the training closures lie) the correlation, the RMSE with means removed, the GV ratio, the DTW
cost and the bilabials' aperture ratio and closed share against the reference's; the rule
(conf/closures.yaml): the highest dev correlation among the settings that close >= 80% of the
reference's share and keep the aperture within 5% of the reference's."""

import argparse
import itertools
import sys
from dataclasses import replace
from pathlib import Path

from vsynth.aam.articulation import articulation
from vsynth.aam.closures import fit, load_settings, phones_from_compact
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import read_frame_rate
from vsynth.scoring.score import system_scores
from vsynth.utils.kaldi_io import load_scp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from closure_targets import shape_model  # noqa: E402  (the recipe dir's AAM, pose and landmarks)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--raw", required=True, help="<dir>/<set>/feats.scp: the system's syntheses without the filter")
    parser.add_argument("--config", default="conf/closures.yaml")
    parser.add_argument("--dump", default="dump", help="the network's inputs (<dump>/<set>/{ids,numerics}.scp)")
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.2, 0.3, 0.4])
    parser.add_argument("--weights", nargs="+", type=float, default=[0.8, 1.0])
    parser.add_argument("--widths", nargs="+", type=float, default=[0.3, 0.5])
    parser.add_argument("--commits", nargs="+", type=float, default=[0.0, 0.5, 1.0])
    parser.add_argument("--positions", nargs="+", default=["centre"], choices=["centre", "learnt"])
    args = parser.parse_args()
    model, pose, to_points = shape_model()
    rate = read_frame_rate("data/train")
    closures = fit(load_scp("data/train/feats.scp"), read_ctm("data/train/phones.ctm"), to_points, rate,
                   load_settings(args.config))
    print(f"gate: {closures.summary}")
    print("| set | threshold | weight | width | commit | position | correlation | RMSE, means removed | GV | DTW | "
          "bilabials: "
          "aperture / the reference's | closed / the reference's | meets |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    settings = [None] + list(itertools.product(args.thresholds, args.weights, args.widths, args.commits,
                                               args.positions))
    for name in ("dev", "test"):
        ref, phones = load_scp(f"data/{name}/feats.scp"), read_ctm(f"data/{name}/phones.ctm")
        raw = load_scp(Path(args.raw) / name / "feats.scp")
        ids, num = load_scp(f"{args.dump}/{name}/ids.scp"), load_scp(f"{args.dump}/{name}/numerics.scp")
        units = {u: phones_from_compact(ids[u], num[u], rate) for u in raw}
        r = articulation(ref, phones, rate, to_points)["bilabials"]
        for setting in settings:
            if setting is None:
                out, cells = raw, "none | | | | "
            else:
                th, w, d, c, pos = setting
                f = replace(closures, settings=replace(closures.settings, threshold=th, weight=w, width=d, commit=c,
                                                       position=pos))
                out = {u: f.apply(m, units[u], rate) for u, m in raw.items()}
                cells = f"{th:g} | {w:g} | {d:g} | {c:g} | {pos}"
            s = system_scores(ref, out, shape_model=(model, pose))
            a = articulation(out, phones, rate, to_points)["bilabials"]
            ratio, closed = a["ratio"] / r["ratio"], a["closed_share"] / max(r["closed_share"], 1e-9)
            meets = "yes" if closed >= 0.8 and abs(ratio - 1) <= 0.05 else ""
            print(f"| {name} | {cells} | {s['correlation']['mean']:.4f} | {s['rmse_centred']['mean']:.1f} | "
                  f"{s['gv_ratio']['mean']:.2f} | {s['dtw']['mean']:.1f} | "
                  f"{a['ratio']:.4f} / {r['ratio']:.4f} ({ratio:.3f}) | "
                  f"{100 * a['closed_share']:.1f}% / {100 * r['closed_share']:.1f}% ({closed:.2f}) | {meets} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

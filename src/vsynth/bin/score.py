"""Stage 5: score systems against the tracked reference and write the results.

  score [--systems exp/systems.tsv] <ref-feats.scp> <out-dir> <name>=<synth-feats.scp> ...
Writes <out>/<name>.json per system, with --word-train <out>/words.json (the word classifier's accuracy on
the real tracks and every synthesis), <out>/RESULTS.md (tables shaped as Tables 3 and 5 of Thangthai et al.
2016; each system placed by its row of the table of syntheses) and, with --phones-ctm,
<out>/figure1.png: one coefficient over time, the reference against the systems, with phone
boundaries as vertical lines."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.aam.articulation import articulation as measure
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import stream_rate
from vsynth.scoring.report import figure1, seed_systems, write_results
from vsynth.scoring.score import landmarks, system_scores
from vsynth.scoring.words import TooFewWords, WordProxyError
from vsynth.systems import read_systems
from vsynth.utils.fileio import atomic_write
from vsynth.utils.kaldi_io import load_scp


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--figure-utt", help="utterance of the figure (default: the first)")
    parser.add_argument("--figure-systems", default="B,C", help="systems drawn in the figure")
    parser.add_argument("--phones-ctm", help="phone boundaries for the figure")
    parser.add_argument("--aam-dir", help="the AAM model dir (aam.npz, background.json), for the landmark error")
    parser.add_argument("--protocol", help="JSON of the protocol the table opens with (corpus, counts, network)")
    parser.add_argument("--asr-dir", help="recognition scores (<dir>/<mode>/score.json) of the recognised rows")
    parser.add_argument("--word-train", help="data dir (feats.scp, words.ctm) the word classifier is trained on")
    parser.add_argument("--word-dev", help="data dir whose real tracks choose the word classifier's shrinkage")
    parser.add_argument("--words-ctm", help="the scored set's word boundaries (default: beside ref_scp)")
    parser.add_argument("--word-classes", help="<class> <word> ... per line: word accuracy per class")
    parser.add_argument("--systems", dest="table", help="the table of syntheses (default: the seed's systems)")
    parser.add_argument("--voices", help="the acoustic models on other voices (local/acoustic_voices.sh's voices.json)")
    parser.add_argument("--scored", help="the scored set's description, where it is not the recipe's own test set")
    parser.add_argument("ref_scp")
    parser.add_argument("out_dir")
    parser.add_argument("systems", nargs="+", help="name=feats.scp")
    return parser


def word_proxy(args, refs: dict, syns: dict, rate: float) -> dict:
    """The word classifier of vsynth.scoring.words, trained on --word-train's tracks, its shrinkage
    chosen on --word-dev's; its accuracy on the reference (the real tracks) and on every system."""
    from vsynth.scoring.words import check_split, read_word_classes, train_classifier, word_accuracy, word_segments

    train_dir, dev_dir = Path(args.word_train), Path(args.word_dev or args.word_train)
    words_ctm = args.words_ctm or str(Path(args.ref_scp).parent / "words.ctm")
    scored_words = read_ctm(words_ctm)
    sets = {}
    for d in (train_dir, dev_dir):
        if stream_rate(d / "feats.scp") != rate:
            raise WordProxyError(
                f"{d}/feats.scp is at {stream_rate(d / 'feats.scp'):g} fps, the scored set at {rate:g}"
            )
        sets[d] = (load_scp(d / "feats.scp"), read_ctm(d / "words.ctm"))
    check_split(set(refs), set(sets[train_dir][0]), set(sets[dev_dir][0]))
    dim = next(iter(refs.values())).shape[1]
    train = word_segments(*sets[train_dir], rate)[:2]
    dev = word_segments(*sets[dev_dir], rate)[:2] if dev_dir != train_dir else (np.zeros((0, 1)), [])
    classifier = train_classifier(train, dev)
    classes = read_word_classes(args.word_classes) if args.word_classes else None
    out = {
        "classifier": {
            "train": str(train_dir), "dev": str(dev_dir), "train_words": len(train[1]),
            "vocabulary": len(classifier.vocabulary), "shrinkage": classifier.shrinkage,
            "dev_accuracy": {str(k): v for k, v in classifier.dev_accuracy.items()},
        },
        "systems": {},
    }
    for name, stream in [("reference", refs), *syns.items()]:
        kept = {u: np.asarray(m)[:, :dim] for u, m in stream.items() if u in refs}
        feats, labels, _ = word_segments(kept, scored_words, rate)
        out["systems"][name] = word_accuracy(classifier, feats, labels, classes)
    ref = out["systems"]["reference"]
    print(f"score: word classifier ({len(classifier.vocabulary)} words, shrinkage {classifier.shrinkage:g}): "
          f"{100 * ref['accuracy']:.1f}% of {ref['words']} words on the real tracks")
    return out


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)

    try:
        table = read_systems(args.table) if args.table else seed_systems()
    except ValueError as e:
        print(f"score: ERROR: {e}", file=sys.stderr)
        return 1
    by_name = {s.name: s for s in table}
    refs = load_scp(args.ref_scp)
    rate = stream_rate(args.ref_scp)  # the reference's frame rate (its data dir's); every system's must be it
    protocol = json.loads(Path(args.protocol).read_text()) if args.protocol else {}
    protocol["feature_rate"] = rate
    shape_model, iod = None, None
    if args.aam_dir:
        from vsynth.aam.background import load_background
        from vsynth.aam.model import AAM

        model = AAM.load(Path(args.aam_dir) / "aam.npz")
        _, info = load_background(args.aam_dir)
        shape_model, iod = (model, np.array(info["pose"])), info.get("inter_ocular_px")
        protocol.setdefault("iod_px", iod)
    scores, syns = {}, {}
    for item in args.systems:
        name, _, scp = item.partition("=")
        if stream_rate(scp) != rate:
            print(f"score: ERROR: system {name} ({scp}) is at {stream_rate(scp):g} fps, the reference "
                  f"{args.ref_scp} at {rate:g}", file=sys.stderr)
            return 1
        syns[name] = load_scp(scp)
        try:
            scores[name] = system_scores(refs, syns[name], shape_model=shape_model, iod=iod)
        except ValueError as e:
            print(f"score: ERROR: system {name} ({scp}): {e}", file=sys.stderr)
            return 1
        with atomic_write(out / f"{name}.json") as f:
            json.dump(scores[name], f, indent=1)
        s = scores[name]
        print(
            f"score: {name}: correlation {s['correlation']['mean']:.3f} ({s['correlation']['std']:.3f}), "
            f"RMSE {s['rmse']['mean']:.3f} ({s['rmse']['std']:.3f}), means removed {s['rmse_centred']['mean']:.3f}, "
            f"GV ratio {s['gv_ratio']['mean']:.2f}"
            + (f", landmarks {s['landmark_px']['mean']:.2f} px" if "landmark_px" in s else "")
        )
    recognition = {}
    if args.asr_dir:
        for name in scores:
            mode = by_name[name].recognition if name in by_name else "-"
            f = Path(args.asr_dir) / mode / "score.json"
            if mode != "-" and f.is_file():
                recognition[mode] = json.loads(f.read_text())
    phones = None
    if args.phones_ctm:
        phones = read_ctm(args.phones_ctm)
    articulation = None
    if shape_model is not None and phones is not None:
        def to_points(coefficients):
            return landmarks(shape_model[0], coefficients, shape_model[1])

        articulation = {}
        for name, stream in [("reference", refs), *syns.items()]:
            articulation[name] = measure({u: m for u, m in stream.items() if u in refs}, phones, rate, to_points)
        with atomic_write(out / "articulation.json") as f:
            json.dump(articulation, f, indent=1)
    words = None
    if args.word_train:
        try:
            words = word_proxy(args, refs, syns, rate)
        except TooFewWords as e:
            print(f"score: WARNING: no word accuracy: {e}", file=sys.stderr)
            (out / "words.json").unlink(missing_ok=True)
        except (WordProxyError, OSError, ValueError) as e:
            print(f"score: ERROR: the word classifier: {e}", file=sys.stderr)
            return 1
        else:
            with atomic_write(out / "words.json") as f:
                json.dump(words, f, indent=1)
    voices = json.loads(Path(args.voices).read_text()) if args.voices else None
    write_results(scores, out / "RESULTS.md", len(refs), protocol, recognition, articulation, table, words, voices,
                  args.scored)
    if phones is not None:
        utt = args.figure_utt or sorted(refs)[0]
        shown = {n: syns[n] for n in args.figure_systems.split(",") if n in syns} or syns
        figure1(refs, shown, utt, phones[utt], out / "figure1.png", rate=rate)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

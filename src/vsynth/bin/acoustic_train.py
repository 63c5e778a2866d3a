"""Stage 8 for the acoustic model: train the sequence model of an acoustic config
(conf/acoustic/*.yaml) on the filterbank frames of <dump>/train (the clean recordings and their
augmented copies) against their AAM trajectories, early stopping on <dump>/dev (clean), as the
sequence models of the label-driven systems train (src/vsynth/dnn/seqtrain.py). Writes
<out>/{best.pt,epoch-N.pt,history.json,curve.png,stats.npz,acoustic.json}."""

import argparse
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from vsynth.acoustic.model import load_acoustic_config, model_inputs, write_info
from vsynth.data.datadir import read_frame_rate
from vsynth.dnn.data import FrameSet
from vsynth.features.outputs import floor_std, with_deltas
from vsynth.utils.config import ConfigError
from vsynth.utils.kaldi_io import load_scp


def get_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", required=True)
    p.add_argument("--resume", default="true", choices=["true", "false"])
    p.add_argument("dump_dir", help="<dump>/{train,dev}/{feats,targets}.scp (vsynth.bin.acoustic_dump)")
    p.add_argument("out_dir")
    return p


def frame_set(feats: dict, targets: dict, acoustic, stats: dict, rate: float, where: str,
              phones: dict | None = None) -> FrameSet:
    utts = sorted(feats)
    dense, ys, offsets, ids = [], [], [0], []
    for utt in utts:
        if utt not in targets:
            raise ValueError(f"{where}: utterance {utt} has features but no AAM targets")
        x = model_inputs(feats[utt], acoustic, stats, rate)
        y = with_deltas(targets[utt])
        if len(x) != len(y):
            raise ValueError(f"{where}: utterance {utt}: {len(x)} feature frames, {len(y)} target frames")
        dense.append(x)
        ys.append(((y - stats["outputs_mean"]) / stats["outputs_std"]).astype(np.float32))
        offsets.append(offsets[-1] + len(x))
        if phones is not None:
            if utt not in phones:
                raise ValueError(f"{where}: utterance {utt} has no frame phones (phones.scp; phone_weight > 0)")
            ids.append(np.asarray(phones[utt][:, 0], np.int64))
    n = offsets[-1]
    return FrameSet(utts, np.array(offsets), np.zeros((n, 0), np.int64), np.vstack(dense), np.vstack(ys), 1, 0,
                    dv_ids=np.concatenate(ids) if phones is not None else None)


def statistics(feats: dict, targets: dict) -> dict:
    """The clean training recordings' log-mel mean and variance (the causal normalisation's prior)
    and the AAM outputs' (static + deltas) mean and floored standard deviation."""
    clean = [u for u in feats if "-aug" not in u]
    x = np.vstack([feats[u] for u in clean]).astype(np.float64)
    y = np.vstack([with_deltas(targets[u]) for u in clean]).astype(np.float64)
    return {"fbank_mean": x.mean(0), "fbank_var": x.var(0), "outputs_mean": y.mean(0),
            "outputs_std": floor_std(y.std(0))}


def main(argv=None) -> int:
    from vsynth.dnn.seqtrain import train_seq
    from vsynth.dnn.train import TrainingError

    args = get_parser().parse_args(argv)
    try:
        settings = load_acoustic_config(args.config)
    except ConfigError as e:
        print(f"acoustic_train: ERROR: {e}", file=sys.stderr)
        return 1
    dump, out = Path(args.dump_dir), Path(args.out_dir)
    rate = read_frame_rate(dump / "train")
    sets = {}
    phones = {}
    for x in ("train", "dev"):
        sets[x] = (load_scp(dump / x / "feats.scp", dim=settings.acoustic.num_bins), load_scp(dump / x / "targets.scp"))
        if settings.acoustic.phone_weight:
            f = dump / x / "phones.scp"
            if not f.is_file():
                print(f"acoustic_train: ERROR: {f}: phone_weight > 0 needs the frames' phones (a data dir with "
                      "phones.ctm when stage 7 dumped it)", file=sys.stderr)
                return 1
            phones[x] = load_scp(f, dim=1)
    stats = statistics(*sets["train"])
    train = frame_set(*sets["train"], settings.acoustic, stats, rate, str(dump / "train"), phones.get("train"))
    dev = frame_set(*sets["dev"], settings.acoustic, stats, rate, str(dump / "dev"), phones.get("dev"))
    out.mkdir(parents=True, exist_ok=True)
    provenance = {"acoustic": asdict(settings.acoustic), "train_utts": len(train.utts), "dev_utts": len(dev.utts),
                  "train_frames": len(train), "targets_sum": float(train.targets[:, 0].sum())}
    print(f"acoustic_train: {len(train.utts)} training recordings (with copies), {len(train)} frames; "
          f"{len(dev.utts)} dev, {len(dev)} frames; inputs of {settings.acoustic.input_dim}")
    try:
        history = train_seq(settings.network, train, dev, np.arange(train.dense.shape[1]), stats, rate, out,
                            resume=args.resume == "true", log=lambda m: print(m, flush=True), provenance=provenance)
    except TrainingError as e:
        print(f"acoustic_train: ERROR: {e}", file=sys.stderr)
        return 1
    tmp = out / "stats.tmp.npz"
    np.savez(tmp, **stats)
    tmp.replace(out / "stats.npz")
    write_info(out, settings, rate, {"train_utts": len(train.utts), "train_frames": len(train),
                                     "dev_utts": len(dev.utts), "best_dev_loss": float(min(history["dev"]))})
    print(f"acoustic_train: {len(history['dev'])} epochs, best dev loss {min(history['dev']):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Stage 8: train one DNN system (a feature system of <features-dir>, a network of conf/dnn/) on
the stage-7 archives (dump/{train,dev}).

Writes <exp>/{config.yaml,input.json,epoch-N.pt,best.pt,history.json,curve.png}; --resume true
continues from the last epoch checkpoint. Started by torchrun (WORLD_SIZE > 1, as
steps/train_dnn.sh --num-procs N does), it trains data-parallel: the global batch is the config's
batch_size, split among the processes (vsynth.dnn.distributed), and process 0 writes the files."""

import argparse
import json
from dataclasses import asdict
from pathlib import Path

import yaml

from vsynth.data.datadir import read_frame_rate
from vsynth.dnn.data import load_frames, load_stats
from vsynth.dnn.distributed import init_from_env, leave, shutdown
from vsynth.dnn.seqconfig import SeqConfig
from vsynth.dnn.systems import dense_positions, num_dvs_of, system_groups
from vsynth.dnn.train import load_network_config, train
from vsynth.utils.fileio import atomic_write
from vsynth.utils.stamp import signature


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--config", required=True, help="the network and its training, e.g. conf/dnn/default.yaml")
    parser.add_argument("--features", required=True, help="the feature system: <features-dir>/<name>.yaml")
    parser.add_argument("--features-dir", default="conf/features")
    parser.add_argument("--resume", default="false", choices=["true", "false"])
    parser.add_argument("dump_dir", help="dump/ with train/, dev/ and stats.npz")
    parser.add_argument("dv_model", help="exp/dv/dv_model.npz, or none")
    parser.add_argument("exp_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    world = init_from_env()
    rc = None
    try:
        rc = _train(args, world)
    finally:
        shutdown(finished=rc == 0)
    return leave(rc, world)  # a torchrun process exits here (vsynth.dnn.distributed.leave says why)


def _train(args, world) -> int:
    main_process = world is None or world.rank == 0
    config = load_network_config(args.config)
    if isinstance(config, SeqConfig) and world is not None:
        raise ValueError(f"{args.config}: a sequence model ({config.model}) trains in one process (no --num-procs)")
    system = system_groups(args.features_dir, args.features)
    groups = system.groups
    num_dvs = num_dvs_of(args.dv_model)
    stats = load_stats(Path(args.dump_dir) / "stats.npz")
    multi = bool(getattr(config, "dv_weight", 0))  # a multi-task model's DV targets: the dump's DV tier
    train_set = load_frames(Path(args.dump_dir) / "train", system, num_dvs, stats, dv_ids=multi)
    dev_set = load_frames(Path(args.dump_dir) / "dev", system, num_dvs, stats, dv_ids=multi)
    if dev_set.window != train_set.window:
        raise ValueError(f"{args.dump_dir}: train and dev are dumped at different frame rates")
    out = Path(args.exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    if main_process:
        _describe(args, config, train_set, dev_set, system, num_dvs, out, world)
    # What the network is trained on; a checkpoint of other inputs is not resumed from.
    dump = Path(args.dump_dir)
    sources = [dump / x / f"{n}.scp" for x in ("train", "dev") for n in ("ids", "numerics", "outputs")]
    sources.append(dump / "stats.npz")
    if args.dv_model != "none":
        sources.append(Path(args.dv_model))
    provenance = {
        "groups": groups,
        "window": train_set.window,
        "num_dvs": num_dvs,
        **{str(p.relative_to(dump)) if p.is_relative_to(dump) else "dv_model": signature(p) for p in sources},
    }
    positions = dense_positions(groups, num_dvs, train_set.window)
    if isinstance(config, SeqConfig):
        from vsynth.dnn.seqtrain import train_seq

        rate = read_frame_rate(Path(args.dump_dir) / "train")
        history = train_seq(config, train_set, dev_set, positions, stats, rate, out, args.resume == "true",
                            provenance=provenance)
    else:
        history = train(config, train_set, dev_set, positions, out, args.resume == "true", provenance=provenance,
                        world=world)
    if main_process:
        print(f"dnn_train: {len(history['dev'])} epochs, best dev loss {min(history['dev']):.4f}")
    return 0


def _describe(args, config, train_set, dev_set, system, num_dvs, out: Path, world) -> None:
    """config.yaml, input.json and the log's first line."""
    with atomic_write(out / "config.yaml") as f:
        yaml.safe_dump(asdict(config), f, sort_keys=True)
    with atomic_write(out / "input.json") as f:
        json.dump(
            {
                "features": args.features,
                "model": getattr(config, "model", "dnn"),
                "groups": system.groups,
                "window_ms": system.window_ms,
                "window": train_set.window,
                "num_dvs": num_dvs,
                "input_dim": train_set.dim,
                "output_dim": int(train_set.targets.shape[1]),
                "train_frames": len(train_set),
                "dev_frames": len(dev_set),
            },
            f,
            indent=2,
        )
    print(
        f"dnn_train: system {args.features}: input dimension {train_set.dim}, {train_set.active.shape[1]} "
        f"active one-hot positions per frame, {len(train_set)} train / {len(dev_set)} dev frames"
    )
    if world is not None:
        share = config.batch_size / world.size
        print(
            f"dnn_train: data-parallel over {world.size} processes (torchrun, gloo): global batch "
            f"{config.batch_size}, {share:g} frames per process and step"
        )


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Benchmark (not a test): the synthesis real-time factor of each model family on one core, the
forward pass of the trained network (numpy, no torch) and MLPG over a dumped set, as stage 9 runs
them; the inputs' loading is left out (every family shares it).
  python tests/bench/seq_rtf.py <dump>/test exp/dv/dv_model.npz exp/dnn_D exp/dnn_D_blstm_mge ...
Prints a markdown table: per model dir its family, seconds of compute, seconds of speech, the
real-time factor (compute / speech) and the frames per second."""

import json
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one thread, numpy's BLAS too
    os.environ.setdefault(_v, "1")

from vsynth.data.datadir import read_frame_rate  # noqa: E402
from vsynth.dnn.data import load_frames, load_stats  # noqa: E402
from vsynth.dnn.infer import load_trained  # noqa: E402
from vsynth.dnn.seqinfer import load_seq_trained  # noqa: E402
from vsynth.dnn.systems import FeatureSystem, dense_positions, num_dvs_of  # noqa: E402
from vsynth.mlpg import mlpg  # noqa: E402


def main() -> None:
    dump, dv_model, exps = Path(sys.argv[1]), sys.argv[2], [Path(p) for p in sys.argv[3:]]
    num_dvs = num_dvs_of(dv_model)
    rate = read_frame_rate(dump)
    print("| model dir | model | compute (s) | speech (s) | real-time factor | frames/s |")
    print("|---|---|---|---|---|---|")
    for exp in exps:
        info = json.loads((exp / "input.json").read_text())
        stats = load_stats(exp / "stats.npz")
        system = FeatureSystem(info["groups"], info["window_ms"])
        data = load_frames(dump, system, num_dvs, stats, outputs=False)
        positions = dense_positions(info["groups"], num_dvs, data.window)
        out_dim = len(stats["outputs_mean"])
        model = info.get("model", "dnn")
        if model == "dnn":
            net = load_trained(exp / "best.pt", data.dim, positions, out_dim)
        else:
            net = load_seq_trained(exp / "best.pt", rate, data.dim, len(positions), out_dim)
        mean, std = stats["outputs_mean"], stats["outputs_std"]
        t0 = time.perf_counter()
        for k in range(len(data.utts)):
            s, e = data.offsets[k], data.offsets[k + 1]
            mlpg(net(data.active[s:e], data.dense[s:e]) * std + mean, std**2)
        seconds = time.perf_counter() - t0
        speech = len(data) / rate
        rtf = seconds / speech
        print(f"| {exp} | {model} | {seconds:.2f} | {speech:.1f} | {rtf:.4f} | {len(data) / seconds:.0f} |")


if __name__ == "__main__":
    main()

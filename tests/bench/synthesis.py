"""Benchmark (not a test): synthesis speed. The real-time factor from stage 6's labels (both tiers)
to the smooth AAM trajectory (label parsing, compact features, sparse inputs, DNN forward pass,
MLPG), and rendering frames/s of the AAM renderer, on one thread: into each frame of the
utterance's video at its tracked pose (the analysis mode), and over the speaker background
(render_video's synthesis path: all of an utterance's frames at once where the renderer can).
  python tests/bench/synthesis.py exp/dnn_PHDV data/test dump/stats.npz exp/dv/dv_model.npz exp/aam/model/aam.npz
(the labels are read from exp/labels/<set>, the set being the data dir's name)
"""

import json
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one thread, numpy's BLAS too
    os.environ.setdefault(_v, "1")

import kaldiio  # noqa: E402
import numpy as np  # noqa: E402

from vsynth.aam.background import background_renderer, load_background  # noqa: E402
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.render import Renderer  # noqa: E402
from vsynth.aam.track import downsample  # noqa: E402
from vsynth.dnn.systems import dense_positions, system_groups  # noqa: E402
from vsynth.dv.learn import dv_symbol  # noqa: E402
from vsynth.features.frames import Compact, active_indices, compact_features  # noqa: E402
from vsynth.labels.context import load_labels, read_label_scps  # noqa: E402
from vsynth.media import read_video  # noqa: E402
from vsynth.mlpg import mlpg  # noqa: E402
from vsynth.utils.fileio import read_dict  # noqa: E402


def load_network(path, dim, positions, out_dim):
    """The trained network as a function of (active, dense) numpy inputs: numpy's forward pass, or
    on an earlier revision's code (tests/bench/before_after.sh) torch's."""
    try:
        from vsynth.dnn.infer import load_trained
    except ImportError:
        import torch

        from vsynth.dnn.train import load_trained as load_torch_trained

        torch.set_num_threads(1)
        model, _ = load_torch_trained(path, dim, positions, out_dim)

        def forward(active, dense):
            with torch.no_grad():
                return model(torch.from_numpy(active), torch.from_numpy(dense)).numpy()

        return forward
    return load_trained(path, dim, positions, out_dim)


def main() -> None:
    exp, data = Path(sys.argv[1]), Path(sys.argv[2])
    stats = dict(np.load(sys.argv[3]))
    num_dvs = len(np.load(sys.argv[4])["centroids"])
    aam = AAM.load(sys.argv[5])
    info = json.loads((exp / "input.json").read_text())
    system = system_groups("conf/features", info["features"])
    rate = float((data / "frame_rate").read_text())
    groups, window = system.groups, system.window(rate)
    pos = dense_positions(groups, num_dvs, window)
    model = load_network(exp / "best.pt", info["input_dim"], pos, info["output_dim"])
    labels = read_label_scps(Path("exp/labels") / data.name)
    dv_index = {dv_symbol(k): k for k in range(num_dvs)}
    utts = sorted(u for u, (_, dv) in labels.items() if dv)
    seconds = 0.0
    t0 = time.perf_counter()
    outputs = {}
    for utt in utts:
        st = load_labels(utt, *labels[utt])
        frames = int(round(st.phones[-1].end * rate))
        seconds += frames / rate
        c = compact_features(st, frames, dv_index, rate)
        c = Compact(c.ids, (c.numerics - stats["numerics_mean"]) / stats["numerics_std"])
        act, dense, _ = active_indices(c, groups, num_dvs, window)
        pred = model(act, dense)
        outputs[utt] = mlpg(pred * stats["outputs_std"] + stats["outputs_mean"], stats["outputs_std"] ** 2)
    compute = time.perf_counter() - t0
    print(f"{len(utts)} utterances, {seconds:.1f} s of speech, system {info['features']} ({info['input_dim']} inputs)")
    print(
        f"labels -> AAM trajectory: {compute:.2f} s, real-time factor {compute / seconds:.4f} "
        f"({seconds / compute:.0f}x faster than real time)"
    )
    renderer = Renderer(aam)
    poses = kaldiio.load_scp("exp/aam/track/test/pose.scp")
    videos = read_dict(data / "video.scp")
    n, t_render = 0, 0.0
    for utt in utts[:5]:
        frames = read_video(videos[utt])
        c = downsample(outputs[utt], 100.0, 25.0, len(frames))
        pose = downsample(np.asarray(poses[utt]), 100.0, 25.0, len(frames))
        t0 = time.perf_counter()
        for k, f in enumerate(frames):
            renderer.paint(c[k], pose[k], f)
        t_render += time.perf_counter() - t0
        n += len(frames)
    print(f"rendering into the videos' frames: {n} frames in {t_render:.2f} s = {n / t_render:.0f} frames/s")
    background, bg_info = load_background(Path(sys.argv[5]).parent)
    bg_renderer = background_renderer(aam, background, bg_info)
    bg_pose = np.asarray(bg_info["pose"], float)
    n, t_render = 0, 0.0
    for utt in utts[:20]:
        c = downsample(outputs[utt], 100.0, 25.0, max(1, int(round(len(outputs[utt]) / 4))))
        t0 = time.perf_counter()
        if hasattr(bg_renderer, "paint_frames"):
            bg_renderer.paint_frames(c, bg_pose, background)
        else:  # an earlier revision's renderer: a frame at a time
            for k in range(len(c)):
                bg_renderer.paint(c[k], bg_pose, background)
        t_render += time.perf_counter() - t0
        n += len(c)
    print(f"rendering over the background: {n} frames in {t_render:.2f} s = {n / t_render:.0f} frames/s")


if __name__ == "__main__":
    main()

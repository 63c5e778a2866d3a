"""Benchmark of the acoustic models (issue 45's goal: the live variant's real-time factor <= 0.05
on one core): each recording of a data dir fed to the live model's stream (AcousticStream) in
--chunk-ms chunks, as audio arrives, and synthesised whole by the offline model, in process with
one BLAS thread; the real-time factor is processing time over audio duration (the first recording
a warm-up). Also the stream's latency: how far the last frame out lags the audio in, at most.

  .venv/bin/python tests/bench/acoustic_rtf.py exp/acoustic_live exp/acoustic_blstm data/test [--chunk-ms 20] [--num 20]
"""

import argparse
import json
import os
import sys
import time

os.environ["OMP_NUM_THREADS"] = "1"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("live_dir")
    parser.add_argument("offline_dir")
    parser.add_argument("data_dir")
    parser.add_argument("--chunk-ms", type=float, default=20.0)
    parser.add_argument("--num", type=int, default=20)
    parser.add_argument("--json")
    args = parser.parse_args()
    import numpy as np

    from vsynth.acoustic.model import SAMPLE_RATE, AcousticModel
    from vsynth.acoustic.stream import AcousticStream
    from vsynth.media import read_audio
    from vsynth.utils.fileio import read_dict

    live, offline = AcousticModel(args.live_dir), AcousticModel(args.offline_dir)
    wavs = read_dict(os.path.join(args.data_dir, "wav.scp"))
    audio = [read_audio(wavs[u]) for u in sorted(wavs)[: args.num + 1]]
    step = int(SAMPLE_RATE * args.chunk_ms / 1000)
    t_live = t_off = dur = 0.0
    lags = []
    for k, x in enumerate(audio):
        t0 = time.perf_counter()
        s = AcousticStream(live)
        out = 0
        for i in range(0, len(x), step):
            out += len(s.push(x[i : i + step]))
            heard = min(i + step, len(x)) / SAMPLE_RATE
            lags.append(heard - out / live.rate)
        s.finish()
        t1 = time.perf_counter()
        offline.trajectory(x)
        t2 = time.perf_counter()
        if k == 0:
            continue  # warm-up
        t_live += t1 - t0
        t_off += t2 - t1
        dur += len(x) / SAMPLE_RATE
    lag = np.array(lags[len(lags) // (args.num + 1):])
    res = {"recordings": len(audio) - 1, "audio_s": round(dur, 2), "chunk_ms": args.chunk_ms,
           "live_rtf": round(t_live / dur, 4), "offline_rtf": round(t_off / dur, 4),
           "lookahead_ms": live.acoustic.total_lookahead_ms(live.net_config, live.rate),
           "lag_ms_max": round(1000 * float(lag.max()), 1), "lag_ms_mean": round(1000 * float(lag.mean()), 1)}
    print(json.dumps(res))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

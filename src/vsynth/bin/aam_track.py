"""Stage 3: track every frame of the videos of a video.scp with an AAM, and write streams at the
modelling rate (the config's frame_rate).

Per utterance the result is cached in <work-dir>/utt/<utt>.npz (atomically), so a killed job resumes
where it stopped. At the end the job writes Kaldi archives (kaldiio):
  feats.ark/scp      the AAM vector at the config's frame_rate (100 fps shipped), cubic-spline resampled
  landmarks.ark/scp  the 34 landmarks (68 values, x0 y0 x1 y1 ...) at the same rate
  pose.ark/scp       the similarity pose (a, b, tx, ty) at the same rate
  utt2num_frames, reinits ('<utt> <count>'), and bad ('<utt> <reason>') for skipped utterances.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import zipfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vsynth.aam.config import load_aam_config  # noqa: E402
from vsynth.aam.detect import NoFaceError  # noqa: E402
from vsynth.aam.fit import Fitter  # noqa: E402
from vsynth.aam.model import AAM  # noqa: E402
from vsynth.aam.track import track_frames, upsample  # noqa: E402
from vsynth.media import MediaError, read_video, video_frame_rate  # noqa: E402
from vsynth.utils.fileio import atomic_path, atomic_write, read_table  # noqa: E402
from vsynth.utils.kaldi_io import write_ark  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", required=True, help="AAM settings, e.g. conf/aam.yaml")
    parser.add_argument(
        "--max-bad-share",
        type=float,
        help="drop an utterance when more than this share of its frames is bad (default: the config's)",
    )
    parser.add_argument(
        "--bad-sigma",
        type=float,
        help="a frame is bad when an AAM coefficient lies beyond this many standard deviations (default: the config's)",
    )
    parser.add_argument(
        "--bad-error", type=float, help="... or when its fit residual exceeds this RMS (grey levels; default: config)"
    )
    parser.add_argument("model", help="aam.npz from stage 2")
    parser.add_argument("video_scp")
    parser.add_argument("work_dir", help="output dir of this job")
    return parser


def video_key(video: str) -> str:
    """What a cached track was made from: the video's path, size and modification time."""
    try:
        st = os.stat(video)
    except OSError:
        return f"{video} missing"
    return f"{os.path.abspath(video)} {st.st_size} {st.st_mtime_ns}"


def track_utterance(utt: str, video: str, model: AAM, fitter: Fitter, config, cache: Path) -> dict:
    # The cache (kept to resume a killed run) is used only for the very video it was made from:
    # another file under the same id, or the same file changed, is tracked afresh.
    key = video_key(video)
    if cache.is_file():
        try:
            with np.load(cache) as z:
                cached = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            cached = {}  # a damaged cache file: track again
        if str(cached.get("video_key", "")) == key:
            return cached
    frames = read_video(video)
    track = track_frames(frames, model, fitter, f"utterance {utt} ({video})", config.reinit_factor, config.reinit_floor)
    result = {
        "features": track.features,
        "landmarks": track.landmarks,
        "pose": track.pose,
        "error": track.error,
        "photometric": track.photometric,
        "reinits": np.array(track.reinits),
        "lost": np.array(track.lost),
        "video_rate": np.array(video_frame_rate(video)),
        "video_key": np.array(key),
    }
    with atomic_path(cache) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **result)
    return result


def main(argv=None) -> int:
    import cv2

    cv2.setNumThreads(1)
    args = get_parser().parse_args(argv)
    config = load_aam_config(args.config)
    for name in ("max_bad_share", "bad_sigma", "bad_error"):
        if getattr(args, name) is None:
            setattr(args, name, getattr(config, name))
    model = AAM.load(args.model)
    fitter = Fitter(model, config.max_iterations, config.tolerance)
    work = Path(args.work_dir)
    (work / "utt").mkdir(parents=True, exist_ok=True)
    done, bad, bridged = [], [], []
    for utt, video in tqdm(read_table(args.video_scp), desc="aam_track", mininterval=5):
        try:
            r = track_utterance(utt, video, model, fitter, config, work / "utt" / f"{utt}.npz")
        except (MediaError, NoFaceError) as e:
            print(f"aam_track: WARNING: skipping {utt}: {e}", file=sys.stderr)
            bad.append((utt, str(e)))
            continue
        # Frames that fit badly (a coefficient far outside the model, or a large residual) are
        # bridged by interpolating between the good frames around them; a clip where they are more
        # than --max-bad-share (corrupt or interlaced video, a face out of view) would poison the
        # statistics of every later stage, so it is named and dropped.
        outlying = np.abs(r["features"] / np.sqrt(model.combined_eigenvalues)).max(1) > args.bad_sigma
        # A frame whose fit is not finite (a diverged fit) counts as fitting badly too.
        finite = np.isfinite(r["features"]).all(1) & np.isfinite(r["landmarks"].reshape(len(outlying), -1)).all(1)
        bad_frames = outlying | (r["error"] > args.bad_error) | ~finite | ~np.isfinite(r["error"])
        bad_share = float(np.mean(bad_frames))
        if bad_share > args.max_bad_share:
            reason = (
                f"unreliable track of {video}: {100 * bad_share:.0f}% of its frames fit badly "
                f"(residual > {args.bad_error} or a coefficient beyond {args.bad_sigma} sd)"
            )
            print(f"aam_track: WARNING: skipping {utt}: {reason}", file=sys.stderr)
            bad.append((utt, reason))
            continue
        if bad_frames.any():
            r = dict(r)
            good = np.nonzero(~bad_frames)[0]
            for key in ("features", "landmarks", "pose"):
                flat = r[key].reshape(len(bad_frames), -1).astype(np.float64)
                for j in range(flat.shape[1]):
                    flat[bad_frames, j] = np.interp(np.nonzero(bad_frames)[0], good, flat[good, j])
                r[key] = flat.reshape(r[key].shape).astype(np.float32)
            bridged.append(f"{utt} {int(bad_frames.sum())}\n")
        done.append((utt, r))
    streams = {"feats": [], "landmarks": [], "pose": []}
    lines_frames, lines_reinit = [], []
    videos = dict(read_table(args.video_scp))
    for utt, r in done:
        rate = video_frame_rate(videos[utt])
        feats = upsample(r["features"], rate, config.frame_rate).astype(np.float32)
        streams["feats"].append((utt, feats))
        streams["landmarks"].append(
            (utt, upsample(r["landmarks"], rate, config.frame_rate).reshape(len(feats), -1).astype(np.float32))
        )
        streams["pose"].append((utt, upsample(r["pose"], rate, config.frame_rate).astype(np.float32)))
        lines_frames.append(f"{utt} {len(feats)}\n")
        lines_reinit.append(f"{utt} {int(r['reinits'])}\n")
    for name, items in streams.items():
        write_ark(work / name, items)
    for name, lines in (
        ("utt2num_frames", lines_frames),
        ("reinits", lines_reinit),
        ("bridged", bridged),
        ("bad", [f"{u} {r}\n" for u, r in bad]),
    ):
        with atomic_write(work / name) as f:
            f.writelines(lines)
    print(f"aam_track: tracked {len(done)} utterances, skipped {len(bad)}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Write utterances of a data dir as a corpus in the generic layout (vsynth.corpus.generic): each
video re-encoded (optionally at another frame rate and size, with its audio), its transcript as
<id>.txt and, on request, its alignments as <id>.TextGrid ("words" and "phones" tiers).

It makes the porting examples: e.g. 300 GRID clips at 30 fps and 640x480 with transcripts only,
or the synthetic corpus at 30 fps with TextGrids. The file id is the utterance id without its
speaker prefix ("s1-bbaf2n" -> "bbaf2n")."""

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from vsynth.data.ctm import read_ctm
from vsynth.media import MediaError, probe_video, read_audio, read_video
from vsynth.utils.fileio import atomic_path, atomic_write, read_dict


def resample_frames(frames: list[np.ndarray], rate_in: float, rate_out: float) -> list[np.ndarray]:
    """Frames at ``rate_out`` taken from the nearest frame at ``rate_in`` (as ffmpeg's fps filter)."""
    n_out = max(1, int(round(len(frames) * rate_out / rate_in)))
    index = np.minimum(np.floor(np.arange(n_out) * rate_in / rate_out + 0.5).astype(int), len(frames) - 1)
    return [frames[i] for i in index]


def write_textgrid(path: Path, duration: float, tiers: dict[str, list]) -> None:
    """A TextGrid with one interval tier per entry of ``tiers`` (name -> segments; sil/sp as empty)."""
    from praatio import textgrid
    from praatio.utilities.constants import Interval

    tg = textgrid.Textgrid()
    for name, segments in tiers.items():
        end = round(max(duration, segments[-1].end), 4)
        entries, last = [], 0.0
        for s in segments:  # times to 0.1 ms, each interval starting where the previous one ended
            start, stop = max(round(s.start, 4), last), min(round(s.end, 4), end)
            if stop > start:
                entries.append(Interval(start, stop, "" if s.symbol in ("sil", "sp") else s.symbol))
                last = stop
        tg.addTier(textgrid.IntervalTier(name, entries, 0.0, end))
    with atomic_path(path) as tmp:
        tg.save(str(tmp), format="long_textgrid", includeBlankSpaces=True)


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--utt-list", help="export these utterances only (first field per line)")
    parser.add_argument("--frame-rate", type=float, help="output frames per second (default: the video's)")
    parser.add_argument("--size", help="output WIDTHxHEIGHT (default: the video's)")
    parser.add_argument("--textgrid", action="store_true", help="write <id>.TextGrid from words.ctm and phones.ctm")
    parser.add_argument("--sample-rate", type=int, default=44100, help="audio sample rate of the videos")
    parser.add_argument("data_dir", help="data dir with video.scp and text (words.ctm, phones.ctm for --textgrid)")
    parser.add_argument("out_dir", help="the corpus folder to write")
    return parser


def main(argv=None) -> int:
    from vsynth.aam.render import write_video

    args = get_parser().parse_args(argv)
    data, out = Path(args.data_dir), Path(args.out_dir)
    videos, text = read_dict(data / "video.scp"), read_dict(data / "text")
    utt2spk = read_dict(data / "utt2spk")
    utts = sorted(videos)
    if args.utt_list:
        with open(args.utt_list, encoding="utf-8") as f:
            wanted = [line.split()[0] for line in f if line.strip()]
        missing = sorted(set(wanted) - set(videos))
        if missing:
            print(
                f"export_generic: ERROR: {len(missing)} listed utterances are not in {data}, e.g. {missing[0]}",
                file=sys.stderr,
            )
            return 1
        utts = sorted(wanted)
    size = None
    if args.size:
        try:
            size = tuple(int(v) for v in args.size.lower().split("x"))
            assert len(size) == 2 and min(size) > 0
        except (ValueError, AssertionError):
            print(f"export_generic: ERROR: --size must be WIDTHxHEIGHT, got '{args.size}'", file=sys.stderr)
            return 1
    ctms = {}
    if args.textgrid:
        for kind in ("words", "phones"):
            if (data / f"{kind}.ctm").is_file():
                ctms[kind] = read_ctm(data / f"{kind}.ctm")
        if not ctms:
            print(f"export_generic: ERROR: --textgrid needs {data}/words.ctm or phones.ctm", file=sys.stderr)
            return 1
    out.mkdir(parents=True, exist_ok=True)
    for utt in tqdm(utts, desc="export_generic", mininterval=5):
        fid = utt[len(utt2spk[utt]) + 1 :] if utt.startswith(utt2spk[utt] + "-") else utt
        video = out / f"{fid}.mp4"
        try:
            if not video.is_file():
                source = probe_video(videos[utt], decode=False)
                rate_in = source.frame_rate
                frames = read_video(videos[utt])
                rate = args.frame_rate or rate_in
                frames = resample_frames(frames, rate_in, rate)
                if size is not None:
                    frames = [cv2.resize(f, size, interpolation=cv2.INTER_LINEAR) for f in frames]
                audio = None
                if source.has_audio:
                    audio = read_audio(videos[utt], args.sample_rate)
                write_video(video, frames, rate, audio, args.sample_rate)
            written = probe_video(video, decode=False)
            duration = written.num_frames / written.frame_rate
        except MediaError as e:
            print(f"export_generic: ERROR: {utt}: {e}", file=sys.stderr)
            return 1
        with atomic_write(out / f"{fid}.txt") as f:
            f.write(text[utt] + "\n")
        if ctms:
            write_textgrid(out / f"{fid}.TextGrid", duration, {k: c[utt] for k, c in ctms.items()})
    print(f"export_generic: {len(utts)} utterances -> {out}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Package an A/B test: the definition (test.json) of the rendered videos of two or more systems
(<name>=<dir of <utt>.mp4>, rendered by steps/render.sh with one renderer and background), over the
sentences every system has, each video named with its SHA-256. With --video-scp the real recordings
are re-encoded beside them (same encoder, the original audio of --wav-scp) for the attention check.

  abtest_package.py [--video-scp data/test/video.scp --wav-scp data/test/wav.scp] [--text data/test/text]
      exp/abtest/test.json PHDV_matched=exp/abtest/video/PHDV_matched HSMM=exp/abtest/video/HSMM"""

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from vsynth.abtest import definition
from vsynth.utils.fileio import read_dict


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--video-scp", help="real recordings for the attention check")
    parser.add_argument("--wav-scp", help="their audio (the original recording's)")
    parser.add_argument("--text", help="the sentences' transcripts (shown on the results page)")
    parser.add_argument("--pairs", default="", help="comma-separated A:B pairs (default: every pair of systems)")
    parser.add_argument("--name", default="Lip animation A/B test", help="the test's title on its pages")
    parser.add_argument("--seed", type=int, default=0, help="the test's seed (viewers' seeds derive from it)")
    parser.add_argument("definition", help="test.json to write")
    parser.add_argument("systems", nargs="+", help="<name>=<dir of <utt>.mp4>")
    return parser


def encode_references(video_scp: str, wav_scp: str | None, utts: list[str], out: Path) -> dict[str, Path]:
    """The real recordings through the renderer's encoder (H.264 + AAC in mp4, which every browser
    plays), with the original audio; an up-to-date one (newer than its source) is kept."""
    from vsynth.aam.render import write_video
    from vsynth.media import read_video, read_wav, video_frame_rate

    videos = read_dict(video_scp)
    wavs = read_dict(wav_scp) if wav_scp else {}
    missing = [u for u in utts if u not in videos]
    if missing:
        raise ValueError(f"{video_scp}: no recording of {len(missing)} test sentence(s), e.g. {missing[0]}")
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for utt in tqdm(utts, desc="reference", mininterval=5):
        dest = out / f"{utt}.mp4"
        sources = [Path(videos[utt])] + ([Path(wavs[utt])] if utt in wavs else [])
        if not (dest.is_file() and all(dest.stat().st_mtime >= s.stat().st_mtime for s in sources)):
            frames = read_video(videos[utt])
            audio, rate = read_wav(wavs[utt]) if utt in wavs else (None, 16000)
            write_video(dest, frames, video_frame_rate(videos[utt]), audio, rate)
        paths[utt] = dest
    return paths


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    videos = {}
    for item in args.systems:
        name, sep, d = item.partition("=")
        if not sep or not name:
            raise ValueError(f"expected <name>=<dir>, got {item!r}")
        found = {p.stem: p for p in sorted(Path(d).glob("*.mp4"))}
        if not found:
            raise ValueError(f"{d}: no rendered video (<utt>.mp4) of system {name}")
        videos[name] = found
    pairs = [tuple(p.split(":")) for p in args.pairs.split(",") if p]
    texts = {}
    if args.text:
        texts = read_dict(args.text, allow_empty_value=True)
    reference = None
    out = Path(args.definition)
    if args.video_scp:
        utts = sorted(set.intersection(*(set(v) for v in videos.values())))
        reference = encode_references(args.video_scp, args.wav_scp, utts, out.parent / "video" / definition.REFERENCE)
    obj = definition.build(out, videos, texts, pairs or None, reference, args.name, args.seed)
    n = len(obj["sentences"])
    print(
        f"abtest_package: {out}: {n} sentences x {len(obj['systems'])} systems ({', '.join(obj['systems'])})"
        f"{' + the real recordings' if reference else ''}, {len(obj['pairs'])} pair(s) of systems"
    )
    dropped = {s: len(v) - n for s, v in videos.items() if len(v) > n}
    for s, k in dropped.items():
        print(f"abtest_package: {k} video(s) of {s} left out: not every system has them", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

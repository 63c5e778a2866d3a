"""A contact-sheet PNG: the middle frame of each mp4 in a directory, in a grid with captions."""

import argparse
import sys
from pathlib import Path

import cv2

from vsynth.aam.render import caption
from vsynth.media import read_video, tile_grid, write_png


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-videos", type=int, default=12)
    parser.add_argument("--columns", type=int, default=3)
    parser.add_argument("video_dir")
    parser.add_argument("png")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    videos = sorted(Path(args.video_dir).glob("*.mp4"))[: args.max_videos]
    if not videos:
        print(f"contact_sheet: ERROR: no mp4 in {args.video_dir}", file=sys.stderr)
        return 1
    tiles = []
    for v in videos:
        frames = read_video(v)
        tile = frames[len(frames) // 2]
        tiles.append(caption(cv2.resize(tile, (tile.shape[1] // 2, tile.shape[0] // 2)), v.stem))
    write_png(args.png, tile_grid(tiles, args.columns))
    print(f"contact_sheet: {len(videos)} videos -> {args.png}")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

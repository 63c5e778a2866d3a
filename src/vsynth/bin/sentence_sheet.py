"""A contact sheet per synthesised sentence: the mouth region at the centre of each of its speech
phones, in order, each tile captioned with the phone and its word (first phone of a word), rows of
--columns tiles, with the sentence on top. Writes <out-dir>/<utt>.png."""

import argparse
from pathlib import Path

import cv2
import numpy as np

from vsynth.bin.phone_sheet import _crop, _label, mouth_painter
from vsynth.data.ctm import read_ctm
from vsynth.data.datadir import stream_rate
from vsynth.media import tile_grid, write_png
from vsynth.phones import SHORT_PAUSE, SILENCE
from vsynth.utils.fileio import read_dict
from vsynth.utils.kaldi_io import iter_scp  # noqa: E402


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--columns", type=int, default=10)
    parser.add_argument("--feats-rate", type=float, help="rate of the streams (default: the frame_rate beside the scp)")
    parser.add_argument("--text", help="the sentences as typed (id then text) for the titles")
    parser.add_argument("model_dir", help="AAM model dir with its background")
    parser.add_argument("feats_scp")
    parser.add_argument("phones_ctm")
    parser.add_argument("words_ctm")
    parser.add_argument("out_dir")
    return parser


def _title(text: str, width: int) -> np.ndarray:
    bar = np.zeros((22, width, 3), dtype=np.uint8)
    cv2.putText(bar, text[:150], (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return bar


def main(argv=None) -> int:


    args = get_parser().parse_args(argv)
    args.feats_rate = args.feats_rate or stream_rate(args.feats_scp)
    background, pose, renderer, neutral = mouth_painter(args.model_dir)
    phones, words = read_ctm(args.phones_ctm), read_ctm(args.words_ctm)
    titles = read_dict(args.text) if args.text else {}
    out = Path(args.out_dir)
    n = 0
    for utt, feats in iter_scp(args.feats_scp):
        starts = {round(w.start, 2): w.symbol for w in words.get(utt, [])}
        tiles = []
        for seg in phones.get(utt, []):
            if seg.symbol in (SILENCE, SHORT_PAUSE):
                continue
            t = min(int((seg.start + seg.end) / 2 * args.feats_rate), len(feats) - 1)
            frame = renderer.paint(np.asarray(feats[t]), pose, background)
            word = starts.get(round(seg.start, 2))
            tiles.append(_label(_crop(frame, neutral), f"{word} /{seg.symbol}/" if word else f"/{seg.symbol}/"))
        if not tiles:
            continue
        grid = tile_grid(tiles, args.columns)
        write_png(out / f"{utt}.png", np.vstack([_title(f"{utt}: {titles.get(utt, '')}", grid.shape[1]), grid]))
        n += 1
    print(f"sentence_sheet: {n} sheets -> {out}")
    return 0 if n else 1


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Stage 7 for the acoustic model: the log-mel filterbank of each recording of a data dir at the
modelling rate (src/vsynth/acoustic/features.py), with ``--targets`` its AAM trajectory beside
it, frame for frame, and ``--copies`` augmented copies of each (src/vsynth/acoustic/augment.py,
their transforms in <out>/augment.tsv). Writes <out>/{feats,targets}.{ark,scp}, utt2num_frames,
frame_rate. A recording that cannot be read is skipped and named; fewer than 95% through is an
error. The features are the filterbank's log energies; normalisation is the model's (stage 8)."""

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vsynth.acoustic.augment import Augmentation, apply, copy_rng, draw, warp_targets
from vsynth.acoustic.features import AudioInputError, fbank
from vsynth.acoustic.model import SAMPLE_RATE, load_acoustic_config
from vsynth.data.datadir import read_frame_rate, write_frame_rate
from vsynth.media import MediaError, read_audio
from vsynth.utils.config import ConfigError
from vsynth.utils.fileio import read_dict, write_table
from vsynth.utils.kaldi_io import load_scp, write_ark


def get_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--config", required=True, help="the acoustic model's settings (conf/acoustic/*.yaml)")
    p.add_argument("--targets", action="store_true", help="write the AAM trajectory (data/<set>/feats.scp) beside")
    p.add_argument("--augment", action="store_true", help="add the config's augmented copies of each recording")
    p.add_argument("data_dir")
    p.add_argument("out_dir")
    return p


def phone_frames(phones, num_frames: int, rate: float, speed: float = 1.0) -> np.ndarray:
    """Each frame's phone (index in vsynth's phone set; 0, sil, outside the phones) of a copy played
    ``speed`` times faster: frame n is the original's time (n + 0.5) * speed / rate."""
    from vsynth.phones import PHONES

    index = {p: k for k, p in enumerate(PHONES)}
    out = np.zeros((num_frames, 1), np.float32)
    t = (np.arange(num_frames) + 0.5) * speed / rate
    for seg in phones:
        out[(t >= seg.start) & (t < seg.end), 0] = index.get(seg.symbol, 0)
    return out


def copies_of(utt, samples, statics, acoustic, augment: bool, rate: float):
    """(name, log-mel frames, targets or None, transforms) of a recording and its copies."""
    c = acoustic.fbank(rate)
    n = len(statics) if statics is not None else None
    yield utt, fbank(samples, c, num_frames=n), statics, Augmentation()
    if not augment:
        return
    for k in range(1, acoustic.copies + 1):
        aug = draw(acoustic, utt, k)
        rng = copy_rng(acoustic.augment_seed + 1, utt, k)  # the noise's and room's own draws
        y = apply(np.asarray(samples, np.float64), aug, c.sample_rate, rng)
        targets = warp_targets(statics, aug.speed) if statics is not None else None
        frames = len(targets) if targets is not None else None
        yield f"{utt}-aug{k}", fbank(y, c, hop_scale=1.0 / aug.shift, warp=aug.warp, num_frames=frames), targets, aug


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    try:
        settings = load_acoustic_config(args.config)
    except ConfigError as e:
        print(f"acoustic_dump: ERROR: {e}", file=sys.stderr)
        return 1
    acoustic = settings.acoustic
    data, out = Path(args.data_dir), Path(args.out_dir)
    wavs = read_dict(data / "wav.scp")
    statics = load_scp(data / "feats.scp") if args.targets else None
    rate = read_frame_rate(data)  # the AAM track's: one filterbank frame per AAM frame
    utts = sorted(wavs) if statics is None else sorted(set(wavs) & set(statics))
    if statics is not None and len(utts) < len(wavs):
        print(f"acoustic_dump: {len(wavs) - len(utts)} recordings of {data} have no AAM track: skipped",
              file=sys.stderr)
    phones = None
    if args.targets and (data / "phones.ctm").is_file():  # the frames' aligned phones (a multi-task head's)
        from vsynth.data.ctm import read_ctm

        phones = read_ctm(data / "phones.ctm")
    feats, targets, rows, lengths, bad, labels = [], [], [], [], [], []
    for utt in tqdm(utts, desc=f"acoustic features of {data}", mininterval=5, disable=None):
        try:
            samples = read_audio(wavs[utt], SAMPLE_RATE)
        except (MediaError, AudioInputError) as e:
            print(f"acoustic_dump: skipping {utt}: {e}", file=sys.stderr)
            bad.append(utt)
            continue
        for name, x, y, aug in copies_of(utt, samples, None if statics is None else statics[utt], acoustic,
                                         args.augment, rate):
            feats.append((name, x))
            if y is not None:
                targets.append((name, y))
            if phones is not None and utt in phones:
                labels.append((name, phone_frames(phones[utt], len(x), rate, aug.speed)))
            rows.append((name, f"{utt} {aug.row()}"))
            lengths.append((name, str(len(x))))
    if not feats or len(utts) - len(bad) < 0.95 * len(utts):
        print(f"acoustic_dump: ERROR: {len(bad)} of {len(utts)} recordings of {data} could not be read "
              f"(fewer than 95% through)", file=sys.stderr)
        return 1
    out.mkdir(parents=True, exist_ok=True)
    write_ark(out / "feats", feats)
    if targets:
        write_ark(out / "targets", targets)
    if labels:
        write_ark(out / "phones", labels)
    write_table(out / "augment.tsv", rows)
    write_table(out / "utt2num_frames", lengths)
    write_frame_rate(out, rate)
    copies = f", {len(feats) - len(utts) + len(bad)} augmented copies" if args.augment else ""
    print(f"acoustic_dump: {len(utts) - len(bad)} recordings of {data}{copies}: {sum(len(x) for _, x in feats)} "
          f"frames of {acoustic.num_bins} log-mel bins -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

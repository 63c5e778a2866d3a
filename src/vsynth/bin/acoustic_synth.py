"""Stage 11 for the acoustic model: the AAM trajectory of each recording of a data dir from its
sound alone (no transcript, no phones): filterbank, the trained acoustic model, MLPG (the live
variant: its streaming MLPG, so its figures are the stream's). Where the data dir has
utt2num_frames (the AAM track's length), that many frames, else one per 10 ms. Writes
<out>/feats.{ark,scp} and frame_rate; a recording that cannot be animated is skipped and named,
fewer than 95% through is an error."""

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from vsynth.acoustic.features import AudioInputError
from vsynth.acoustic.model import SAMPLE_RATE, AcousticModel, check_duration
from vsynth.data.datadir import write_frame_rate
from vsynth.media import MediaError, read_audio
from vsynth.utils.fileio import read_dict
from vsynth.utils.kaldi_io import write_ark


def get_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("model_dir", help="a trained acoustic model (stage 8: best.pt, acoustic.json, stats.npz)")
    p.add_argument("data_dir", help="wav.scp [utt2num_frames]")
    p.add_argument("out_dir")
    return p


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    model = AcousticModel(args.model_dir)
    data = Path(args.data_dir)
    wavs = read_dict(data / "wav.scp")
    lengths = {u: int(n) for u, n in read_dict(data / "utt2num_frames").items()} \
        if (data / "utt2num_frames").is_file() else {}
    items, bad = [], []
    for utt in tqdm(sorted(wavs), desc=f"acoustic synthesis of {data}", mininterval=5, disable=None):
        try:
            check_duration(wavs[utt], model.acoustic)
            samples = read_audio(wavs[utt], SAMPLE_RATE)
            items.append((utt, model.trajectory(samples, lengths.get(utt), where=f"{utt} ({wavs[utt]})",
                                                log=lambda m: print(f"acoustic_synth: {m}", file=sys.stderr))))
        except (MediaError, AudioInputError) as e:
            print(f"acoustic_synth: skipping {utt}: {e}", file=sys.stderr)
            bad.append(utt)
    if not items or len(items) < 0.95 * len(wavs):
        print(f"acoustic_synth: ERROR: {len(bad)} of {len(wavs)} recordings of {data} could not be animated "
              "(fewer than 95% through)", file=sys.stderr)
        return 1
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_ark(out / "feats", items)
    write_frame_rate(out, model.rate)
    print(f"acoustic_synth: {len(items)} recordings of {data} animated from their sound by {args.model_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Stage 11: the acoustic models on voices that are not the speaker's (src/vsynth/acoustic/voices.py):
the test sentences as eSpeak NG voices read them, the test recordings shifted in pitch and formants,
at telephone band; the articulation at phone centres as a ratio to the same model's on the speaker's
own recordings, and the timing of mouth opening against the vowels' aligned starts. Writes
<out>/voices.json, <out>/RESULTS.md and, per condition, its audio (<out>/audio/<condition>/*.wav) and
phones (<out>/audio/<condition>/phones.ctm)."""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vsynth.acoustic.voices import (
    Condition,
    ffmpeg_shift,
    onset_summary,
    opening_onsets,
    parse_conditions,
    telephone,
)
from vsynth.utils.fileio import atomic_write, read_dict

DEFAULT_CONDITIONS = "speaker shift-0.8 shift-1.25 telephone espeak-en-us espeak-en-gb espeak-en-us+f3 espeak-en-us-p85"


def get_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--conditions", default=DEFAULT_CONDITIONS, help=f"space-separated (default: {DEFAULT_CONDITIONS})")
    p.add_argument("--models", required=True, help="name=<acoustic exp dir>, space-separated")
    p.add_argument("--aam-dir", required=True, help="the AAM (aam.npz, background.json) that decodes the landmarks")
    p.add_argument("--nj", type=int, default=1, help="conditions at once (processes)")
    p.add_argument("data_dir", help="the test set: wav.scp, text, phones.ctm, feats.scp (the tracked reference)")
    p.add_argument("out_dir")
    return p


def condition_audio(cond: Condition, data: Path, out: Path, log) -> tuple[dict, dict, dict]:
    """(utt -> 16 kHz samples, utt -> phones, facts) of a condition, its audio and phones written."""
    from vsynth.align.sphinx import SAMPLE_RATE, AlignError, PhoneAligner
    from vsynth.data.ctm import format_ctm_lines, read_ctm
    from vsynth.media import read_audio, resample_int16, write_wav
    from vsynth.speak import SpeakError, Voice, speak

    wavs = read_dict(data / "wav.scp")
    phones = read_ctm(data / "phones.ctm")
    texts = {u: t.split() for u, t in read_dict(data / "text").items()}
    d = out / "audio" / cond.name
    d.mkdir(parents=True, exist_ok=True)
    audio, timed, facts = {}, {}, {"fallback_events": 0, "sentences": 0}
    aligner = PhoneAligner(retry_wide=True) if cond.kind == "espeak" else None
    for utt in tqdm(sorted(wavs), desc=cond.name, mininterval=5, disable=None):
        if cond.kind == "espeak":
            try:
                speech = speak(texts[utt], {}, Voice(cond.voice, pitch=cond.pitch))
            except SpeakError as e:
                log(f"{cond.name}: {utt}: {e}: left out")
                continue
            x = resample_int16(speech.samples, speech.rate, SAMPLE_RATE)
            try:
                timed[utt] = aligner.align(utt, x, texts[utt]).phones
            except AlignError:
                facts["fallback_events"] += 1
                timed[utt] = speech.phones
        else:
            x = read_audio(wavs[utt], SAMPLE_RATE)
            if cond.kind == "shift":
                x = ffmpeg_shift(x, SAMPLE_RATE, cond.factor)
            elif cond.kind == "telephone":
                x = telephone(x, SAMPLE_RATE)
            if utt not in phones:
                continue
            timed[utt] = phones[utt]
        audio[utt] = x
        write_wav(d / f"{utt}.wav", x, SAMPLE_RATE)
        facts["sentences"] += 1
    with atomic_write(d / "phones.ctm") as f:
        for utt in sorted(timed):
            f.write("".join(format_ctm_lines(utt, timed[utt])))
    return audio, timed, facts


_CTX: dict = {}


def _condition(cond: Condition) -> tuple[str, dict, dict | None, dict]:
    """One condition's audio, then every model on it: (name, facts, the tracked reference's figures
    on the speaker's own recordings or None, model -> figures)."""
    from vsynth.aam.articulation import aperture_width as mouth
    from vsynth.aam.articulation import articulation

    c = _CTX
    log = lambda m: print(f"acoustic_voices: {m}", file=sys.stderr, flush=True)  # noqa: E731
    audio, timed, facts = condition_audio(cond, c["data"], c["out"], log)
    refs, rate, to_points = c["refs"], c["rate"], c["to_points"]
    reference = None
    if cond.kind == "speaker":  # the tracked reference on its own recordings
        pts = {u: to_points(refs[u]) for u in audio if u in refs}
        onsets = []
        for u, p in pts.items():
            a, w = mouth(p)
            onsets += opening_onsets(a, w, timed[u], rate)
        reference = {"articulation": articulation(pts, timed, rate), "onsets": onset_summary(onsets)}
    entries = {}
    for name, model in c["models"].items():
        streams, onsets, corr = {}, [], []
        for utt, x in audio.items():
            n = len(refs[utt]) if cond.same_time_axis and utt in refs else None
            traj = model.trajectory(x, n, where=f"{cond.name}/{utt}")
            p = to_points(traj)
            streams[utt] = p
            a, w = mouth(p)
            onsets += opening_onsets(a, w, timed[utt], rate)
            if cond.same_time_axis and utt in refs:
                r = refs[utt][: len(traj), :5]
                corr.append(np.mean([np.corrcoef(r[:, k], traj[: len(r), k])[0, 1] for k in range(r.shape[1])]))
        entry = {"articulation": articulation(streams, timed, rate), "onsets": onset_summary(onsets)}
        if corr:
            entry["correlation"] = float(np.mean(corr))
        entries[name] = entry
        o, art = entry["onsets"], entry["articulation"]
        log(f"{name} on {cond.name}: open vowels {art['open vowels'].get('ratio', float('nan')):.3f}, "
            f"bilabials {art['bilabials'].get('ratio', float('nan')):.3f}, onsets "
            f"{o.get('mean_abs_ms', float('nan')):.1f} ms (signed {o.get('mean_signed_ms', float('nan')):+.1f})"
            + (f", correlation {entry['correlation']:.3f}" if corr else ""))
    return cond.name, facts, reference, entries


def main(argv=None) -> int:
    from vsynth.aam.background import load_background
    from vsynth.aam.model import AAM
    from vsynth.acoustic.model import AcousticModel
    from vsynth.scoring.score import landmarks
    from vsynth.utils.kaldi_io import load_scp

    args = get_parser().parse_args(argv)
    data, out = Path(args.data_dir), Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    conditions = parse_conditions(args.conditions)
    models = {}
    for item in args.models.split():
        name, _, d = item.partition("=")
        models[name] = AcousticModel(d)
    aam = AAM.load(Path(args.aam_dir) / "aam.npz")
    _, info = load_background(args.aam_dir)
    pose = np.array(info["pose"])
    _CTX.update(data=data, out=out, models=models, refs=load_scp(data / "feats.scp"),
                rate=next(iter(models.values())).rate, to_points=lambda c: landmarks(aam, c, pose))
    if args.nj > 1 and len(conditions) > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(min(args.nj, len(conditions))) as pool:
            done = pool.map(_condition, conditions, chunksize=1)
    else:
        done = [_condition(c) for c in conditions]
    results = {"conditions": [c.name for c in conditions], "models": {n: {} for n in models}, "reference": {},
               "facts": {}}
    for name, facts, reference, entries in done:
        results["facts"][name] = facts
        if reference is not None:
            results["reference"] = reference
        for m, e in entries.items():
            results["models"][m][name] = e
    with atomic_write(out / "voices.json") as f:
        json.dump(results, f, indent=1)
    from vsynth.acoustic.report import voices_table

    with atomic_write(out / "RESULTS.md") as f:
        f.write("\n".join(voices_table(results)) + "\n")
    print(f"acoustic_voices: {len(conditions)} conditions x {len(models)} models -> {out}/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())

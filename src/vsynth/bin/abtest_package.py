"""Package a viewing test: its definition (test.json) and its stimuli, every one re-encoded through
one profile (vsynth.abtest.stimuli: the frame size and rate of the renders, constant-bitrate H.264,
AAC, the same frame count for every video of a sentence), so that file size, duration, bitrate or
name cannot tell a synthesis from the real recording.

Modes (--mode):
  ab               pairs of systems side by side (the seed's test); with --video-scp the real
                   recordings for the attention check
  mos              each system and the real recording (--video-scp, needed) alone, rated 1-5
  intelligibility  each system, the real face and a still face ("audio"), with the audio mixed
                   with --noise at each of --snrs dB, and the real face in clean audio for the
                   attention check; GRID's sentences (a letter and a digit) only

The systems are <name>=<dir of <utt>.mp4>, rendered by steps/render.sh with one renderer and
background; the voice of every stimulus is the recording's (--wav-scp), else the render's own.

  abtest_package.py [--mode ab] [--video-scp data/test/video.scp --wav-scp data/test/wav.scp]
      [--text data/test/text] exp/abtest/test.json PHDV_matched=exp/abtest/video/PHDV_matched HSMM=..."""

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from vsynth.abtest import definition, stimuli
from vsynth.utils.fileio import read_dict, sha256_file


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mode", default="ab", choices=definition.MODES, help="the kind of test")
    parser.add_argument("--video-scp", help="the real recordings (the attention check; MOS's hidden reference)")
    parser.add_argument("--wav-scp", help="their audio (the voice of every stimulus)")
    parser.add_argument("--text", help="the sentences' transcripts (results page; intelligibility's keywords)")
    parser.add_argument("--pairs", default="", help="A/B: comma-separated A:B pairs (default: every pair of systems)")
    parser.add_argument("--name", default="Lip animation A/B test", help="the test's title on its pages")
    parser.add_argument("--seed", type=int, default=0, help="the test's seed (viewers' draws and the noise)")
    parser.add_argument("--snrs", default="-9,-6,-3", help="intelligibility: SNRs in dB, comma-separated")
    parser.add_argument("--noise", default="speech-shaped", choices=("speech-shaped", "babble"), help="its noise")
    parser.add_argument("--max-sentences", type=int, default=0, help="at most this many sentences (0: all)")
    parser.add_argument("--nj", type=int, default=1, help="sentences encoded at once (processes)")
    parser.add_argument("--video-kbps", type=int, default=600, help="the stimuli's constant video bitrate")
    parser.add_argument("definition", help="test.json to write")
    parser.add_argument("systems", nargs="+", help="<name>=<dir of <utt>.mp4>")
    return parser


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()[:10]


_CTX: dict = {}


def _init(ctx: dict) -> None:
    _CTX.clear()
    _CTX.update(ctx)


def _sentence(u: str) -> dict[str, Path]:
    """Encode one sentence's stimuli (those not encoded already); returns stimulus -> path."""
    c = _CTX
    systems, renders, videos, speech, profile = c["systems"], c["renders"], c["videos"], c["speech"], c["profile"]
    entries: dict[str, Path] = {}
    jobs = []

    def add(key: str, frames, audio, inputs) -> None:
        path = c["root"] / key.replace("@", "_at_") / f"{u}-{_digest(c['settings'], inputs)}.mp4"
        entries[key] = path
        if not path.is_file():
            jobs.append((path, frames, audio))

    clips = {s: stimuli.read_clip(renders[s][u], profile.sample_rate, speech[u]) for s in systems}
    ref = stimuli.read_clip(videos[u], profile.sample_rate, speech[u]) if u in videos else None
    n = len(ref.frames) if ref else len(clips[systems[0]].frames)
    rate = profile.sample_rate
    voice = stimuli.fit_audio((ref or clips[systems[0]]).audio, rate, n / profile.frame_rate, rate)
    size = (profile.width, profile.height)
    frames = {s: stimuli.fit_frames(x.frames, n, size) for s, x in clips.items()}
    if ref is not None:
        frames[definition.REFERENCE] = stimuli.fit_frames(ref.frames, n, size)
    inputs = {s: sha256_file(renders[s][u]) for s in systems}
    if u in videos:
        inputs[definition.REFERENCE] = sha256_file(videos[u])
    if speech[u]:
        inputs["voice"] = sha256_file(speech[u])
    if c["mode"] != "intelligibility":
        level = stimuli.mix(voice, None, None, rate) if np.any(voice) else voice
        for s in frames:
            add(s, frames[s], level, [inputs[s], inputs.get("voice")])
    else:
        rng = np.random.default_rng([c["seed"], int(hashlib.sha256(u.encode()).hexdigest()[:8], 16)])
        if c["noise"] == "speech-shaped":
            noise = stimuli.speech_shaped_noise(c["spectrum"], len(voice), rng)
        else:
            from vsynth.media import read_audio

            others = [read_audio(speech[x] or renders[systems[0]][x]) for x in c["utts"] if x != u]
            noise = stimuli.babble(others[:50], len(voice), rng)
        frames[definition.AUDIO] = [frames[systems[0]][0]] * n  # a still face: the first frame held
        for x in c["snrs"]:
            mixed = stimuli.mix(voice, noise, x, rate)
            for cond in [*systems, definition.REFERENCE, definition.AUDIO]:
                add(definition.stimulus(cond, x), frames[cond], mixed, [inputs.get(cond), inputs, x])
        add(
            definition.stimulus(definition.REFERENCE, definition.CLEAN),
            frames[definition.REFERENCE],
            stimuli.mix(voice, None, None, rate),
            [inputs],
        )
    stimuli.write_stimuli(jobs, profile)
    sizes = {p.stat().st_size for p in entries.values()}
    if len(sizes) > 1:  # one size for every stimulus of the sentence
        stimuli.pad_to_same_size(list(entries.values()))
    return entries


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    renders = {}
    for item in args.systems:
        name, sep, d = item.partition("=")
        if not sep or not name:
            raise ValueError(f"expected <name>=<dir>, got {item!r}")
        found = {p.stem: p for p in sorted(Path(d).glob("*.mp4"))}
        if not found:
            raise ValueError(f"{d}: no rendered video (<utt>.mp4) of system {name}")
        renders[name] = found
    systems = list(renders)
    texts = read_dict(args.text, allow_empty_value=True) if args.text else {}
    videos = read_dict(args.video_scp) if args.video_scp else {}
    wavs = read_dict(args.wav_scp) if args.wav_scp else {}
    if args.mode in ("mos", "intelligibility") and not videos:
        raise ValueError(f"a {args.mode} test needs the real recordings (--video-scp)")
    utts = sorted(set.intersection(*(set(v) for v in renders.values())))
    if videos:
        missing = [u for u in utts if u not in videos]
        if missing:
            raise ValueError(f"{args.video_scp}: no recording of {len(missing)} test sentence(s), e.g. {missing[0]}")
    if args.mode == "intelligibility":
        kept = [u for u in utts if definition.grid_keywords(texts.get(u, ""))]
        if not kept:
            raise ValueError(
                f"{args.text or 'no --text'}: no sentence follows GRID's grammar (a letter and a digit): "
                "an intelligibility test needs them"
            )
        if len(kept) < len(utts):
            print(
                f"abtest_package: {len(utts) - len(kept)} sentence(s) without GRID's letter and digit left out",
                file=sys.stderr,
            )
        utts = kept
    if args.max_sentences:
        utts = utts[: args.max_sentences]
    out = Path(args.definition)
    root = out.parent / "stimuli"
    snrs = [float(x) for x in args.snrs.split(",") if x.strip()] if args.mode == "intelligibility" else []

    # the profile: the first system's first render's size and rate
    profile = stimuli.profile_of(renders[systems[0]][utts[0]], args.video_kbps)
    # what a stimulus's file name depends on besides its inputs (A/B and MOS stimuli are alike)
    settings = [profile, definition.VERSION] + ([snrs, args.noise, args.seed] if args.mode == "intelligibility" else [])
    from vsynth.media import probe_video

    speech = {}  # the voice of every stimulus: the recording's audio, else the real video's, else the render's
    for u in utts:
        src = wavs.get(u)
        if src is None and u in videos and probe_video(videos[u], decode=False).has_audio:
            src = videos[u]
        speech[u] = src
    spectrum = None
    if args.mode == "intelligibility" and args.noise == "speech-shaped":
        from vsynth.media import read_audio

        spectrum = stimuli.long_term_spectrum([read_audio(speech[u] or renders[systems[0]][u]) for u in utts])
    ctx = {
        "mode": args.mode,
        "systems": systems,
        "renders": renders,
        "videos": videos,
        "speech": speech,
        "profile": profile,
        "settings": settings,
        "root": root,
        "snrs": snrs,
        "noise": args.noise,
        "seed": args.seed,
        "spectrum": spectrum,
        "utts": utts,
    }
    from tqdm import tqdm

    entries: dict[str, dict[str, Path]] = {}
    if args.nj > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(args.nj, _init, (ctx,)) as pool:
            done = list(tqdm(pool.imap(_sentence, utts), total=len(utts), desc=f"{args.mode} stimuli", mininterval=5))
    else:
        _init(ctx)
        done = [_sentence(u) for u in tqdm(utts, desc=f"{args.mode} stimuli", mininterval=5)]
    for u, got in zip(utts, done):
        for key, path in got.items():
            entries.setdefault(key, {})[u] = path
    reference = entries.pop(definition.REFERENCE, None) if args.mode != "intelligibility" else None
    pairs = [tuple(p.split(":")) for p in args.pairs.split(",") if p]
    obj = definition.build(
        out,
        entries,
        texts,
        pairs or None,
        reference,
        args.name,
        args.seed,
        args.mode,
        systems,
        [*systems, definition.REFERENCE, definition.AUDIO] if args.mode == "intelligibility" else None,
        snrs,
        args.noise if args.mode == "intelligibility" else None,
    )
    used = {(out.parent / v["path"]).resolve() for s in obj["sentences"] for v in s["videos"].values()}
    stale = [p for p in root.rglob("*.mp4") if p.resolve() not in used]
    for p in stale:
        p.unlink()
    n = len(obj["sentences"])
    sizes = {}
    for s in obj["sentences"]:
        for k, v in s["videos"].items():
            sizes.setdefault(k.split("@")[0], []).append((out.parent / v["path"]).stat().st_size)
    spread = "; ".join(f"{k} {np.mean(v) / 1000:.1f} kB" for k, v in sizes.items())
    print(
        f"abtest_package: {out}: {args.mode} test of {n} sentences x {len(systems)} systems ({', '.join(systems)})"
        f"{' + the real recordings' if videos else ''}; {sum(len(s['videos']) for s in obj['sentences'])} stimuli "
        f"at {profile.width}x{profile.height}, {profile.frame_rate:g} fps, {profile.video_kbps} kbit/s "
        f"(mean sizes: {spread}); {len(stale)} stale stimuli removed"
    )
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

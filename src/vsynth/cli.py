"""The ``vsynth`` command: a trained speaker's model package, used from the shell.

  vsynth say "<text>" -o out.mp4 --model <package>       typed text -> mp4 (or .json: the timings,
                                                           landmarks, visemes and mouth curves)
  vsynth say "<text>" --speak espeak -o out.mp4 ...       ... spoken by eSpeak NG, timed to its audio
  vsynth say --sentences list.txt -o <dir> --model <package> [--nj N]
                                                           one sentence a line -> <dir>/<id>.mp4
  vsynth lipsync speech.wav -o out.mp4 --model <package> [--transcript "<text>"]
                                                           (-o out.json beside any TTS's wav: its phone,
                                                           word and viseme timings and the curves)
  vsynth export --format arkit -o out.csv --model <package> "<text>"   (or --audio a.wav, --animation a.json)
                                                           an animation tool's format (vsynth.exports)
  vsynth package <recipe-dir> <package-dir> [--tar]       a trained recipe dir -> its package
  vsynth info <package>                                   what a package holds, and its scores
  vsynth serve --model <package> [--host 127.0.0.1] [--port 8080]   the HTTP service (vsynth.service)

Run ``vsynth <command> --help`` for each command's options.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import shlex  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402


def _model_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", "-m", default=os.environ.get("VSYNTH_MODEL"),
                   help="the model package: a dir or .tar of steps/export_model.sh (default: $VSYNTH_MODEL)")
    p.add_argument("--system", help="one of the package's systems (default: the package's, chosen on dev)")


def _output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=float, help="frame rate of the video and curves (default: the speaker's video's, "
                   "30 for curves)")
    p.add_argument("--still", action="store_true", help="a still head (no head motion or blinks)")
    p.add_argument("--json", action="store_true", help="also write <out>.json (timings, landmarks, visemes, curves)")


def _speak_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--speak", choices=["espeak"], help="speak the text with eSpeak NG (Debian's espeak-ng) and time "
                   "the animation to its audio, which the video carries")
    p.add_argument("--voice", default="en-us", help="eSpeak NG's voice (espeak-ng --voices: en-us, en-gb, "
                   "en-gb-scotland, en-us+f3, ...)")
    p.add_argument("--speak-rate", type=int, default=175, help="eSpeak NG's rate, words a minute (80-450)")
    p.add_argument("--pitch", type=int, default=50, help="eSpeak NG's pitch (0-99)")
    p.add_argument("--speak-timing", choices=["events", "align"], default="events",
                   help="the phones' times: eSpeak's own events (default), or its audio force-aligned by stage 1")


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vsynth", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="<command>")
    p = sub.add_parser("say", help="animate typed text", description="Animate typed text: an mp4 of the speaker "
                       "saying it (or, with an output ending in .json, its timings, landmarks, visemes and curves).")
    p.add_argument("text", nargs="*", help="the sentence (words joined by spaces)")
    p.add_argument("--sentences", help="a file of sentences, one a line (blank lines skipped); -o is then a dir")
    p.add_argument("--ids", action="store_true", help="each line of --sentences is '<id> <sentence>'")
    p.add_argument("--utt", help="the sentence's id (names its head motion and blinks; default 'say')")
    p.add_argument("-o", "--output", required=True, help="the mp4 or .json to write (a dir with --sentences)")
    p.add_argument("--nj", type=int, default=1, help="jobs for --sentences, each loading the package once")
    _speak_args(p)
    p.add_argument("--cmd", help="the job runner for --nj (default: $decode_cmd of a recipe's cmd.sh, else "
                   "utils/run_local.sh; utils/slurm.sh puts the jobs on a Slurm cluster)")
    _model_arg(p)
    _output_args(p)
    p = sub.add_parser("lipsync", help="animate a recording", description="Animate a recording: the phones "
                       "force-aligned to its transcript; without one, the sound itself through an acoustic model, "
                       "or the phones recognised (--mode; default: the package's choice on dev); the audio muxed.")
    p.add_argument("audio", help="a recording (wav, or any format FFmpeg reads)")
    p.add_argument("--transcript", help="what is said (default: none, see --mode)")
    p.add_argument("--mode", help="without a transcript: acoustic (the sound itself; acoustic:<name> for one of "
                   "the package's models), recognise (the phones recognised, then the network); default: the "
                   "package's default_lipsync, chosen on dev")
    p.add_argument("--live", action="store_true", help="the live acoustic model, the recording fed to its stream "
                   "in 20 ms chunks as it would arrive (at most 100 ms of look-ahead); prints its real-time factor")
    p.add_argument("--tts", action="store_true", help="the audio is a TTS engine's speech of exactly --transcript: "
                   "align with wide beams where the default search finds nothing")
    p.add_argument("--utt", default="audio", help="the recording's id")
    p.add_argument("-o", "--output", required=True, help="the mp4 or .json to write")
    _model_arg(p)
    _output_args(p)
    p = sub.add_parser("export", help="an animation in an animation tool's format",
                       description="Animate typed text, a recording or an animation document and write it in an "
                       "animation tool's format (vsynth.exports): " + ", ".join(
                           f"{k} ({v})" for k, v in {"openxr": "OpenXR's 15 visemes, .json or .csv",
                                                      "arkit": "ARKit blend shapes, Live Link Face CSV",
                                                      "gltf": "glTF 2.0 mouth mesh with morph targets, .glb or .gltf",
                                                      "moho": "Moho switch file", "papagayo": "Papagayo-NG .pg2",
                                                      "rhubarb": "Rhubarb's JSON", "rhubarb-tsv": "Rhubarb's TSV",
                                                      "json": "vsynth's animation document"}.items()) + ".")
    p.add_argument("text", nargs="*", help="the sentence to animate")
    p.add_argument("--format", "-f", help="the format (default: the one the output's suffix names: .glb/.gltf, "
                   ".dat, .pg2, .tsv)")
    p.add_argument("-o", "--output", required=True, help="the file to write")
    p.add_argument("--audio", help="animate this recording instead (with --transcript, force-aligned)")
    p.add_argument("--transcript", help="what --audio says")
    p.add_argument("--tts", action="store_true", help="--audio is a TTS engine's speech of exactly --transcript "
                   "(wide beams where the aligner's default search finds nothing)")
    p.add_argument("--animation", help="export this animation document (a .json of vsynth say/lipsync/export)")
    p.add_argument("--utt", default="say", help="the utterance's id")
    p.add_argument("--fps", type=float, default=60.0, help="frames a second of the exported curves (Moho: 24-100)")
    p.add_argument("--targets", help="gltf: the morph targets, 'arkit' (default), 'openxr', or names of one of "
                   "them; openxr: the visemes written (default all 15)")
    p.add_argument("--weight-scale", type=float, default=1.0, help="the weights' full scale: 1 (ARKit, OpenXR, "
                   "glTF), 100 for Unity's blend shapes (arkit, openxr)")
    p.add_argument("--preston-blair", action="store_true", help="moho: Preston Blair's shape names (MBP, etc, "
                   "E, AI, O, U, FV, L, rest) instead of Rhubarb's A-H and X")
    p.add_argument("--sound-file", default="", help="the audio file the document names (Rhubarb's soundFile, "
                   "Papagayo's sound_path; default: --audio's)")
    _model_arg(p)
    _speak_args(p)
    p = sub.add_parser("package", help="package a trained recipe dir",
                       description="Write the model package of a recipe dir that ./run.sh trained.")
    p.add_argument("recipe_dir")
    p.add_argument("package_dir")
    p.add_argument("--systems", help="comma-separated systems of exp/systems.tsv (default: every no-video DNN)")
    p.add_argument("--licence", help="the data's licence (default: the corpus recipe's)")
    p.add_argument("--tar", action="store_true", help="also write <package-dir>.tar")
    p = sub.add_parser("info", help="what a package holds")
    p.add_argument("package")
    p = sub.add_parser("serve", help="the HTTP service", description="Serve a package over HTTP (vsynth.service): "
                       "POST /v1/animate, GET /healthz, GET /openapi.json.")
    _model_arg(p)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--api-key-file", help="a file holding the API key clients send as X-API-Key "
                   "(default: $VSYNTH_API_KEY; none: no key needed)")
    p.add_argument("--workers", type=int, default=1, help="synthesis threads")
    p.add_argument("--queue", type=int, default=32, help="requests waiting beyond the running ones before 503")
    p.add_argument("--log-file", help="structured (JSON lines) request log (default: stderr)")
    p.add_argument("--request-timeout", type=float, default=30.0, help="seconds a connection has to send a whole "
                   "request from its first byte (or from connecting) before it is closed: slow clients")
    p.add_argument("--live-system", help="the streaming system of /v1/live and the live page (default: the "
                   "package's first; 'none': no live synthesis)")
    p.add_argument("--live-streams", type=int, default=16, help="live streams at once (more are refused, 1013)")
    p.add_argument("--live-idle-s", type=float, default=30.0, help="seconds a live client may stay silent between "
                   "utterances before it is closed")
    p.add_argument("--live-send-timeout-s", type=float, default=10.0, help="seconds a live client may leave a "
                   "message unread before it is closed")
    return parser


def _fail(msg: str) -> int:
    print(f"vsynth: ERROR: {msg}", file=sys.stderr)
    return 1


def _load(args, check="used"):
    """The package's synthesizer; its files' hashes checked as each is read (the service: all at start)."""
    from vsynth.api import Synthesizer

    if not args.model:
        raise ValueError("no model package given (--model <dir or .tar>, or $VSYNTH_MODEL)")
    return Synthesizer.load(args.model, args.system, check=check)


def _write(anim, out: Path, args, json_also: bool) -> None:
    import json

    from vsynth.utils.fileio import atomic_write

    if out.suffix == ".json" or json_also:
        js = out if out.suffix == ".json" else out.with_suffix(".json")
        with atomic_write(js) as f:
            json.dump(anim.to_dict(fps=args.fps or 30.0), f)
    if out.suffix != ".json":
        anim.render(out, fps=args.fps, face_motion=not args.still, progress=anim.duration > 30)
    for w in anim.warnings:
        print(f"vsynth: WARNING: {w}", file=sys.stderr)


def _say(args) -> int:

    if args.sentences:
        if args.text:
            return _fail("give the sentence or --sentences, not both")
        return _say_list(args)
    if not args.text:
        return _fail("no text (vsynth say \"<sentence>\" -o out.mp4)")
    anim = _one(args, lambda synth: _from_text(synth, args, " ".join(args.text), args.utt or "say"))
    if anim is None:
        return 1
    print(f"vsynth: {' '.join(anim.text)}: {anim.duration:.2f} s, {len(anim.phones)} phones -> {args.output}")
    return 0


def _from_text(synth, args, text: str, utt: str):
    """Typed text animated, timed by the duration model or (--speak espeak) spoken by eSpeak NG."""
    if getattr(args, "speak", None) == "espeak":
        from vsynth.speak import SpeakError, Voice

        try:
            voice = Voice(args.voice, args.speak_rate, args.pitch).check()
        except SpeakError as e:
            raise ValueError(str(e)) from None
        return synth.speak(text, utt, voice, args.speak_timing)
    return synth.from_text(text, utt)


def _one(args, animate):
    """One animation, ``animate(synthesizer)``, written to ``args.output`` (.mp4 or .json); None
    (the error said) where the output, the package or the input is bad."""
    from vsynth.api import InputError
    from vsynth.package import PackageError

    out = Path(args.output)
    if out.suffix not in (".mp4", ".json"):
        _fail(f"{out}: the output is an .mp4 or a .json")
        return None
    try:
        anim = animate(_load(args))
        _write(anim, out, args, args.json)
    except (InputError, PackageError, ValueError, OSError) as e:
        _fail(str(e))
        return None
    return anim


def _say_list(args) -> int:
    from tqdm import tqdm

    from vsynth.api import InputError
    from vsynth.package import PackageError
    from vsynth.text.frontend import read_sentence_lines

    src = Path(args.sentences)
    out = Path(args.output)
    try:
        rows, problems = read_sentence_lines(src, args.ids, src.stem)
    except OSError as e:
        return _fail(str(e))
    if problems:
        for p in problems:
            print(f"vsynth: ERROR: {p}", file=sys.stderr)
        return _fail(f"{len(problems)} bad line(s) in {src}; nothing written")
    out.mkdir(parents=True, exist_ok=True)
    if args.nj > 1 and len(rows) > 1:
        return _say_jobs(args, rows, out)
    try:
        synth = _load(args)
    except (PackageError, ValueError, OSError) as e:
        return _fail(str(e))
    failed = 0
    for utt, text, where in tqdm(rows, desc="vsynth say", disable=len(rows) < 5, file=sys.stderr):
        try:
            _write(_from_text(synth, args, text, utt), out / f"{utt}.mp4", args, args.json)
        except (InputError, ValueError) as e:
            print(f"vsynth: ERROR: {where}: {e}", file=sys.stderr)
            failed += 1
    print(f"vsynth: {len(rows) - failed} of {len(rows)} sentences -> {out}/<id>.mp4")
    return 1 if failed else 0


def _runner(cmd: str | None) -> list[str]:
    if cmd:
        return shlex.split(cmd)
    if os.environ.get("decode_cmd"):
        return shlex.split(os.environ["decode_cmd"])
    local = Path(__file__).resolve().parents[2] / "utils/run_local.sh"
    if not local.is_file():
        raise FileNotFoundError("no job runner: give --cmd (e.g. utils/run_local.sh of the vsynth source tree)")
    return [str(local)]


def _say_jobs(args, rows, out: Path) -> int:
    """The sentences split over ``--nj`` jobs of the recipe's job runner, each loading the package once."""
    nj = min(args.nj, len(rows))
    split = out / "split"
    split.mkdir(exist_ok=True)
    for j in range(nj):
        part = rows[j::nj]
        (split / f"{j + 1}.txt").write_text("".join(f"{u} {t.strip()}\n" for u, t, _ in part), encoding="utf-8")
    cmd = [sys.executable, "-m", "vsynth.cli", "say", "--ids", "--sentences", str(split / "JOB.txt"),
           "-o", str(out), "--model", str(Path(args.model).resolve())]
    for flag, value in (("--system", args.system), ("--fps", args.fps)):
        if value is not None:
            cmd += [flag, str(value)]
    cmd += ["--still"] * args.still + ["--json"] * args.json
    if args.speak:
        cmd += ["--speak", args.speak, "--voice", args.voice, "--speak-rate", str(args.speak_rate), "--pitch",
                str(args.pitch), "--speak-timing", args.speak_timing]
    (out / "log").mkdir(exist_ok=True)
    try:
        runner = _runner(args.cmd)
    except FileNotFoundError as e:
        return _fail(str(e))
    proc = subprocess.run([*runner, f"JOB=1:{nj}", str(out / "log/say.JOB.log"), *cmd])
    n = len(list(out.glob("*.mp4")))
    print(f"vsynth: {nj} jobs: {n} videos in {out} (logs: {out}/log/say.*.log)")
    return proc.returncode


def _live_lipsync(synth, args):
    """The recording through the live acoustic model's stream, 20 ms at a time (vsynth lipsync --live)."""
    import time

    import numpy as np

    from vsynth.acoustic.model import SAMPLE_RATE
    from vsynth.acoustic.stream import stream_file
    from vsynth.api import Animation, InputError
    from vsynth.media import MediaError

    model = synth.acoustic(None, live=True)
    try:
        samples, native = synth._read_audio(args.audio, SAMPLE_RATE)
    except MediaError as e:
        raise InputError(f"audio: {e}") from None
    t0 = time.perf_counter()
    frames = [f for _, f in stream_file(model, samples, 20.0)]
    took = time.perf_counter() - t0
    aam = np.vstack(frames)
    print(f"vsynth: live acoustic model {model.name}: {len(aam)} frames in {took:.2f} s for "
          f"{len(samples) / SAMPLE_RATE:.2f} s of audio (real-time factor {took / (len(samples) / SAMPLE_RATE):.3f}; "
          f"look-ahead {model.acoustic.total_lookahead_ms(model.net_config, model.rate):g} ms)", file=sys.stderr)
    anim = Animation(args.utt, [], [], [], None, aam, synth.rate, f"acoustic:{model.name}", "sound", [], _synth=synth)
    anim.audio = native
    return anim


def _lipsync(args) -> int:
    if not Path(args.audio).is_file():
        return _fail(f"{args.audio}: no such file")
    if args.live:
        if args.transcript or args.mode:
            return _fail("--live streams the sound itself: no --transcript or --mode")
        anim = _one(args, lambda synth: _live_lipsync(synth, args))
    else:
        anim = _one(args, lambda synth: synth.from_audio(args.audio, args.transcript, args.utt, args.tts, args.mode))
    if anim is None:
        return 1
    said = f"'{' '.join(anim.text)}'" if anim.text else f"the sound itself, {anim.system}"
    print(f"vsynth: {args.audio}: {said} ({anim.timing}), {anim.duration:.2f} s -> {args.output}")
    return 0


def _export(args) -> int:
    """An animation (typed text, a recording, or an animation document) in an animation tool's format."""
    from vsynth.api import InputError
    from vsynth.exports import ExportError, check_format, check_fps, format_of
    from vsynth.package import PackageError

    given = [bool(args.text), bool(args.audio), bool(args.animation)]
    if sum(given) != 1:
        return _fail("give one of: the text, --audio <file>, --animation <json>")
    try:
        fmt = check_format(args.format or format_of(args.output))
        check_fps(args.fps, fmt)
    except ExportError as e:
        return _fail(str(e))
    if args.audio and not Path(args.audio).is_file():
        return _fail(f"{args.audio}: no such file")
    try:
        synth = _load(args)
        if args.animation:
            anim = synth.from_document(args.animation)
        elif args.audio:
            anim = synth.from_audio(args.audio, args.transcript, args.utt, args.tts)
        else:
            anim = _from_text(synth, args, " ".join(args.text), args.utt)
        sound = args.sound_file or (str(Path(args.audio).resolve()) if args.audio else "")
        options = {"weight_scale": args.weight_scale, "targets": args.targets, "preston_blair": args.preston_blair}
        anim.export(args.output, fmt, args.fps, sound, **options)
    except (InputError, PackageError, ValueError, OSError) as e:
        return _fail(str(e))
    for w in anim.warnings:
        print(f"vsynth: WARNING: {w}", file=sys.stderr)
    said = " ".join(anim.text) if anim.text else f"the sound itself ({anim.system})"
    print(f"vsynth: {said}: {anim.duration:.2f} s at {args.fps:g} fps -> {args.output} ({fmt})")
    return 0


def _package(args) -> int:
    from vsynth.package import PackageError, export, write_tar

    try:
        export(args.recipe_dir, args.package_dir, args.systems.split(",") if args.systems else None, args.licence)
        if args.tar:
            write_tar(args.package_dir, f"{args.package_dir.rstrip('/')}.tar")
            print(f"vsynth: {args.package_dir.rstrip('/')}.tar")
    except (PackageError, OSError) as e:
        return _fail(str(e))
    return 0


def _info(args) -> int:
    from vsynth.package import PackageError, open_package

    try:
        pkg = open_package(args.package)
    except PackageError as e:
        return _fail(str(e))
    m = pkg.manifest
    size = sum((pkg.path / f).stat().st_size for f in m["files"])
    print(f"{pkg.path}: vsynth model package, format {m['format_version']}, made by vsynth {m['vsynth_version']}")
    print(f"  speaker {m['speaker']} of {m['corpus'].get('name')}; licence: {m['licence']}")
    print(f"  {len(m['files'])} files, {size / 1e6:.1f} MB, every hash checked; AAM at {m['frame_rate']:g} fps")
    for name, s in m["systems"].items():
        sc = s["test_scores"].get("aligned") or {}
        fig = f"test correlation {sc['correlation']:.3f}, RMSE {sc['rmse']:.3f}" if "rmse" in sc else "no test scores"
        star = " (default)" if name == m["default_system"] else ""
        print(f"  system {name}{star}: {s['label']}, {s['model']}, DVs {s['dvs']}; {fig}")
    return 0


def _serve(args) -> int:
    from vsynth.package import PackageError

    try:
        from vsynth.service import serve
    except ImportError as e:
        return _fail(f"the service needs its web stack ({e}); run utils/setup_env.sh")
    key = None
    if args.api_key_file:
        try:
            key = Path(args.api_key_file).read_text(encoding="utf-8").strip()
        except OSError as e:
            return _fail(str(e))
        if not key:
            return _fail(f"{args.api_key_file}: empty API key")
    elif os.environ.get("VSYNTH_API_KEY"):
        key = os.environ["VSYNTH_API_KEY"]
    try:
        synth = _load(args, check="all")
        live = _live(synth, args.live_system)
    except (PackageError, ValueError, OSError) as e:
        return _fail(str(e))
    from vsynth.live import LiveLimits

    limits = LiveLimits(idle_s=args.live_idle_s, send_timeout_s=args.live_send_timeout_s, max_streams=args.live_streams)
    if not args.request_timeout > 0:
        return _fail(f"--request-timeout must be > 0 seconds, got {args.request_timeout}")
    return serve(synth, args.host, args.port, key, args.workers, args.queue, args.log_file, live, limits,
                 args.request_timeout)


def _live(synth, name: str | None):
    """The synthesizer of the package's streaming system (a feature system with lookahead_ms) for the
    live endpoint: ``name``, or the first the package has; None for 'none' or where it has none."""
    from vsynth.api import Synthesizer
    from vsynth.package import PackageError

    systems = synth.package.manifest["systems"]
    streaming = [s for s, info in systems.items() if info.get("lookahead_ms") is not None]
    if name == "none" or (name is None and not streaming):
        return None
    name = name or streaming[0]
    if name not in streaming:
        raise PackageError(f"{synth.package.path}: {name!r} is not one of its streaming systems "
                           f"({', '.join(streaming) or 'none'})")
    return synth if name == synth.system else Synthesizer(synth.package, name)


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    return {"say": _say, "lipsync": _lipsync, "export": _export, "package": _package, "info": _info,
            "serve": _serve}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())

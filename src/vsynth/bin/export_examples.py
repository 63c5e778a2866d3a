"""Every export format of one animation, and what the consumers make of it (docs/exports/): a
recording with its transcript (phones force-aligned, as vsynth lipsync) or typed text, animated by
a model package and written as <out>/<name>.{openxr.json, openxr.csv, arkit.csv, glb, gltf, dat,
pg2, rhubarb.json, tsv, json}; the glTF checked by the Khronos glTF-Validator (where node and
gltf-validator are installed: utils/setup_tools.sh --exports true) into <out>/<name>.validator.json,
and imported by Blender in the background (where installed) into <out>/<name>.blender.json, with a
still of three frames (the start, the lips' widest, a bilabial's centre) in <out>/<name>.blender.png.

  export_examples [--fps 60] [--transcript "<text>"] [--text "<text>"] [--name N] <package> <wav or -> <out-dir>
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

FILES = {"openxr.json": "openxr", "openxr.csv": "openxr", "arkit.csv": "arkit", "glb": "gltf", "gltf": "gltf",
         "dat": "moho", "pg2": "papagayo", "rhubarb.json": "rhubarb", "tsv": "rhubarb-tsv", "json": "json"}
ROOT = Path(__file__).resolve().parents[3]
VALIDATOR = ROOT / ".tools/node/node_modules/gltf-validator"
BLENDER_FPS = 24  # Blender's default scene rate: its glTF importer keys frame t * 24


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fps", type=float, default=60.0)
    parser.add_argument("--transcript", help="what the recording says")
    parser.add_argument("--text", help="typed text instead of a recording (give - as the wav)")
    parser.add_argument("--name", default="example")
    parser.add_argument("--doc-fps", type=float, default=25.0, help="the frame rate of the .json document")
    parser.add_argument("package")
    parser.add_argument("wav")
    parser.add_argument("out_dir")
    return parser


def validate(glb: Path) -> dict | None:
    """The glTF-Validator's report summary of a file, or None where node or the validator is missing."""
    if not shutil.which("node") or not VALIDATOR.is_dir():
        return None
    script = ("const v = require(process.argv[1]); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2]))).then(r => console.log("
              "JSON.stringify({numErrors: r.issues.numErrors, numWarnings: r.issues.numWarnings, "
              "numInfos: r.issues.numInfos, messages: r.issues.messages, validator: r.validatorVersion})))"
              ".catch(e => { console.error(String(e)); process.exit(2); });")
    out = subprocess.run(["node", "-e", script, str(VALIDATOR), str(glb)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def blender(glb: Path, report: Path, png: Path | None = None, frames=()) -> dict | None:
    """Blender's import of a glTF (vsynth/bin/blender_gltf.py in its Python), or None without Blender."""
    if not shutil.which("blender"):
        return None
    cmd = ["blender", "-b", "--python", str(Path(__file__).with_name("blender_gltf.py")), "--", str(glb), str(report)]
    if png is not None:
        cmd += [str(png)] + [str(f) for f in frames]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or not report.is_file():
        raise RuntimeError(f"blender could not import {glb}: {proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return json.loads(report.read_text())


def main(argv=None) -> int:
    from vsynth.api import Synthesizer

    args = get_parser().parse_args(argv)
    synth = Synthesizer.load(args.package)
    if args.text:
        anim = synth.from_text(args.text, args.name)
        sound = ""
    else:
        anim = synth.from_audio(args.wav, args.transcript, args.name)
        sound = Path(args.wav).name
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for suffix, fmt in FILES.items():
        fps = args.doc_fps if fmt == "json" else args.fps
        anim.export(out / f"{args.name}.{suffix}", fmt, fps, sound)
    track = anim.track(args.fps)
    glb = out / f"{args.name}.glb"
    report = validate(glb)
    if report is not None:
        (out / f"{args.name}.validator.json").write_text(json.dumps(report, indent=1) + "\n")
        print(f"export_examples: glTF-Validator {report['validator']}: {report['numErrors']} errors, "
              f"{report['numWarnings']} warnings")
    opening = np.linalg.norm(track.landmarks[:, 18] - track.landmarks[:, 14], axis=-1)
    bilabial = [p for p in anim.phones if p.symbol in ("p", "b", "m")]
    picks = [0.0, float(track.times[int(np.argmax(opening))])]
    if bilabial:
        picks.append(0.5 * (bilabial[0].start + bilabial[0].end))
    frames = [int(round(t * BLENDER_FPS)) for t in picks]
    got = blender(glb, out / f"{args.name}.blender.json", out / f"{args.name}.blender.png", frames)
    if got is not None:
        m = got["meshes"][0]
        print(f"export_examples: Blender {got['blender']}: mesh {m['name']}, {m['vertices']} vertices, "
              f"{len(m['shape_keys'])} shape keys ({', '.join(m['shape_keys'][:3])}, ...), {m['keyframes']} keyframes; "
              f"still of frames {frames} (t = {', '.join(f'{t:.2f}' for t in picks)} s)")
    print(f"export_examples: {' '.join(anim.text)} ({anim.duration:.2f} s) -> {out}/{args.name}.*", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

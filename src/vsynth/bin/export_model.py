"""Stage 15: the trained speaker as a self-contained model package (src/vsynth/package.py).

  export_model [--systems a,b] [--licence L] [--tar] <recipe-dir> <package-dir>
  export_model --list-inputs [--systems a,b] <recipe-dir> <package-dir>
      the recipe files the package is made of, one a line (steps/export_model.sh's inputs)
"""

import argparse
import sys
from pathlib import Path

from vsynth.package import PackageError, export, plan, write_tar


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--systems", default="", help="comma-separated systems (default: every no-video DNN system)")
    parser.add_argument("--licence", help="the data's licence (default: the corpus recipe's)")
    parser.add_argument("--tar", action="store_true", help="also write <package-dir>.tar")
    parser.add_argument("--list-inputs", action="store_true", help="print the recipe files the package copies")
    parser.add_argument("recipe_dir")
    parser.add_argument("package_dir")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    systems = [s for s in args.systems.split(",") if s] or None
    try:
        if args.list_inputs:
            copies, _ = plan(args.recipe_dir, systems, args.licence)
            # and the choices on dev the manifest records (stage 12)
            chosen = [Path(args.recipe_dir) / "exp" / f for f in ("default_system", "default_lipsync")]
            print("\n".join(sorted({str(p) for p in copies.values()} | {str(p) for p in chosen if p.is_file()})))
            return 0
        export(args.recipe_dir, args.package_dir, systems, args.licence)
        if args.tar:
            tar = f"{args.package_dir.rstrip('/')}.tar"
            write_tar(args.package_dir, tar)
            print(f"export_model: {tar}")
    except (PackageError, OSError) as e:
        print(f"export_model: ERROR: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

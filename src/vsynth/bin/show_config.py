"""Print a settings file with its ``base`` chain merged in, as sorted YAML (what a stage copies into
its exp dir and keys its caches on: comments and layout do not count), or with --files the files of
the chain (what a stage's up-to-date check depends on).

--validate <kind> first loads the file as that stage's settings (every key, type and range, the
class's own checks): a step calls it before any work or cleanup, so a typo stops it with one line
naming the file and the key. --check <kind>=<file>... validates several at once and prints nothing
(run.sh checks every config it is given before stage 0)."""

import argparse
import sys

import yaml

from vsynth.utils.config import read_settings, settings_files


def _dvpred(path):
    from vsynth.dv.predict import load_predictor_config

    return load_predictor_config(path, min_ms=1.0)  # the DV model's shortest DV is only known at stage 5


def _dnn(path):
    from vsynth.dnn.config import load_network_config

    return load_network_config(path)


def _loader(kind: str):
    import importlib

    table = {
        "aam": ("vsynth.aam.config", "load_aam_config"),
        "dv": ("vsynth.dv.learn", "load_dv_config"),
        "hsmm": ("vsynth.hsmm.model", "load_hsmm_config"),
        "dominance": ("vsynth.dominance.model", "load_dominance_config"),
        "g2p": ("vsynth.text.g2p", "load_g2p_config"),
        "duration": ("vsynth.duration.model", "load_duration_config"),
        "synthetic": ("vsynth.synthetic.corpus", "load_config"),
        "acoustic": ("vsynth.acoustic.model", "load_acoustic_config"),
    }
    if kind == "dnn":
        return _dnn
    if kind == "dvpred":
        return _dvpred
    if kind not in table:
        raise ValueError(f"unknown kind of settings {kind!r} (one of {', '.join(sorted([*table, 'dnn', 'dvpred']))})")
    module, name = table[kind]
    return getattr(importlib.import_module(module), name)


KINDS = ("aam", "dv", "dvpred", "dnn", "hsmm", "dominance", "g2p", "duration", "synthetic", "acoustic")


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--files", action="store_true", help="list the files of the base chain instead")
    parser.add_argument("--validate", choices=KINDS, help="load it as this stage's settings first")
    parser.add_argument("--check", action="store_true", help="the arguments are <kind>=<file>: validate each")
    parser.add_argument("config", nargs="+")
    return parser


def main(argv=None) -> int:
    args = get_parser().parse_args(argv)
    if args.check:
        for item in args.config:
            kind, sep, path = item.partition("=")
            if not sep or kind not in KINDS:
                print(f"show_config: ERROR: {item}: expected <kind>=<file>, kind one of {', '.join(KINDS)}",
                      file=sys.stderr)
                return 1
            try:
                _loader(kind)(path)
            except (OSError, ValueError, yaml.YAMLError) as e:
                text = str(e)
                print(f"show_config: ERROR: {text if path in text else f'{path}: {text}'}", file=sys.stderr)
                return 1
        return 0
    if len(args.config) != 1:
        print("show_config: ERROR: one settings file (or --check <kind>=<file>...)", file=sys.stderr)
        return 1
    config = args.config[0]
    try:
        if args.validate:
            _loader(args.validate)(config)
        if args.files:
            print("\n".join(str(p) for p in settings_files(config)))
        else:
            yaml.safe_dump(read_settings(config), sys.stdout, sort_keys=True)
    except (OSError, ValueError, yaml.YAMLError) as e:
        text = str(e)
        print(f"show_config: ERROR: {text if config in text else f'{config}: {text}'}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

"""Print the key of an acoustic config's feature dump: a hash of the settings the dump depends on
(the filterbank's and the augmentation's, not the network's), so that acoustic models of the
same features share one dump (dump_acoustic/<key>).

  python3 -m vsynth.bin.acoustic_key conf/acoustic/blstm.yaml"""

import hashlib
import json
import sys
from dataclasses import asdict

from vsynth.acoustic.model import DUMP_SETTINGS, load_acoustic_config


def dump_key(path) -> str:
    a = asdict(load_acoustic_config(path).acoustic)
    return hashlib.sha256(json.dumps({k: a[k] for k in DUMP_SETTINGS}, sort_keys=True).encode()).hexdigest()[:10]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 1
    print(dump_key(argv[0]))
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

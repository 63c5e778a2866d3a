"""Exit 0 where a transcript file (Kaldi text: <utt> <words>) has sentences in GRID's grammar (a
letter and a digit, the keywords of the intelligibility test), 1 where it has none; prints how
many do.

  abtest_keywords.py data/test/text"""

import sys

from vsynth.abtest.definition import grid_keywords
from vsynth.utils.fileio import read_dict


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    texts = read_dict(argv[0], allow_empty_value=True)
    n = sum(grid_keywords(t) is not None for t in texts.values())
    print(f"abtest_keywords: {argv[0]}: {n} of {len(texts)} sentences have GRID's letter and digit")
    return 0 if n else 1


if __name__ == "__main__":
    sys.exit(main())

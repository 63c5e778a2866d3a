"""The entry point of every tool: expected failures end in one line, not a traceback.

An expected failure is bad input, a bad config, a missing file, a read-only directory or a full
disk: the ``ValueError`` family (every vsynth error derives from it) and ``OSError``. The tool then
prints ``<tool>: ERROR: <message>`` (the message names the file or utterance) and exits 1; the
traceback is kept for debugging, appended to ``$VSYNTH_ERROR_LOG`` (utils/run_local.sh points it
at the job's log) or else to a file under ``$TMPDIR/vsynth-tracebacks`` that the line names.
``VSYNTH_DEBUG=1`` lets the exception through. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import sys
import tempfile
import traceback
import zipfile
from pathlib import Path
from typing import Callable, NoReturn

EXPECTED = (ValueError, OSError, EOFError, zipfile.BadZipFile)


def _keep_traceback(tool: str, text: str) -> str:
    """Write the traceback where it is kept; returns where (for the message)."""
    target = os.environ.get("VSYNTH_ERROR_LOG")
    commented = "".join(f"# {line}\n" for line in text.rstrip("\n").splitlines())
    try:
        if target:
            with open(target, "a", encoding="utf-8") as f:
                f.write(f"# traceback of the error below, kept for debugging:\n{commented}")
            return target
        d = Path(os.environ.get("TMPDIR") or tempfile.gettempdir()) / "vsynth-tracebacks"
        d.mkdir(parents=True, exist_ok=True)
        path = d / f"{tool}.{os.getpid()}.txt"
        path.write_text(text, encoding="utf-8")
        return str(path)
    except OSError:  # a full disk or read-only dir: the one line still goes out
        return ""


def split_list(value: str, what: str = "list") -> list[str]:
    """The items of an option's list (``--seq-confs "a.yaml b.yaml"``): split as the shell splits
    words, so that an item with a space is quoted inside the list (``"'my confs/a.yaml' b.yaml"``);
    a value that is one existing path is that path, spaces and all. Unbalanced quotes: ValueError
    naming ``what``."""
    import shlex

    value = value.strip()
    if value and os.path.exists(value):
        return [value]
    try:
        return shlex.split(value)
    except ValueError as e:
        raise ValueError(f"{what} {value!r}: {e} (quote an item with a space: \"'my dir/a.yaml' b.yaml\")") from None


def run_main(main: Callable[..., int | None], argv=None) -> NoReturn:
    """``sys.exit(main(argv))``, turning expected failures into one line on stderr."""
    tool = main.__module__.rsplit(".", 1)[-1]
    if tool == "__main__":
        tool = Path(sys.argv[0]).stem
    try:
        rc = main(argv)
    except KeyboardInterrupt:
        print(f"{tool}: interrupted", file=sys.stderr)
        sys.exit(130)
    except EXPECTED as e:
        if os.environ.get("VSYNTH_DEBUG") == "1":
            raise
        where = _keep_traceback(tool, traceback.format_exc())
        message = str(e) or type(e).__name__
        if isinstance(e, OSError) and e.filename and str(e.filename) not in message:
            message = f"{message}: {e.filename}"
        print(f"{tool}: ERROR: {message}" + (f" (traceback in {where})" if where else ""), file=sys.stderr)
        sys.exit(1)
    sys.exit(rc or 0)

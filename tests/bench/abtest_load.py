"""Load on the A/B test server: --viewers concurrent scripted viewers (plain HTTP clients, one
thread each, each from its own loopback address, released together) each start the test and vote
every pair: with --watch after reporting a play-through that takes the pair's duration (the
server's rule, as the page does), or with --no-require-play at once, as fast as the server answers.
Bounded: --pairs votes per viewer and a --deadline in seconds. Checks that every vote was stored
exactly once and that no request failed; prints the figures.

  python tests/bench/abtest_load.py --viewers 50 --pairs 20 --watch exp/abtest/test.json /tmp/abtest_load
  python tests/bench/abtest_load.py --viewers 50 --pairs 20 --no-require-play exp/abtest/test.json /tmp/abtest_load"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
import threading
import time
from pathlib import Path

from vsynth.abtest import definition
from vsynth.abtest.simulate import Preference, Server, fresh_database, http_panel_viewer, systems_by_hash


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--viewers", type=int, default=50)
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--attention", type=int, default=1)
    parser.add_argument("--threads", type=int, default=16, help="server threads")
    parser.add_argument(
        "--watch", action="store_true", help="play each pair through (its duration) before voting, as the page does"
    )
    parser.add_argument("--no-require-play", action="store_true", help="serve without the play-through rule")
    parser.add_argument("--deadline", type=float, default=300, help="seconds before the run gives up")
    parser.add_argument("definition")
    parser.add_argument("out")
    args = parser.parse_args()
    out = Path(args.out)
    db = fresh_database(out)
    d = definition.load(args.definition)
    systems_of = systems_by_hash(d)
    cast, errors, spans = {}, [], {}
    with Server(
        args.definition,
        db,
        [
            "--pairs",
            str(args.pairs),
            "--attention",
            str(args.attention),
            "--threads",
            str(args.threads),
            "--viewers-per-minute",
            "0",
            *(["--no-require-play"] if args.no_require_play else []),
        ],
        log=out / "server.log",
    ) as srv:
        barrier = threading.Barrier(args.viewers, timeout=60)

        def viewer(k: int) -> None:
            try:
                barrier.wait()
                t = time.monotonic()
                cast[k] = http_panel_viewer(
                    srv.url,
                    systems_of,
                    Preference(d.systems[0], 0.8),
                    seed=k,
                    max_trials=args.pairs + args.attention + 1,
                    watch=args.watch,
                    source=f"127.0.{1 + k // 250}.{1 + k % 250}",  # a client each
                )
                spans[k] = time.monotonic() - t
            except Exception as e:  # noqa: BLE001 - counted and reported
                errors.append(f"viewer {k}: {e!r}")

        threads = [threading.Thread(target=viewer, args=(k,), daemon=True) for k in range(args.viewers)]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        for t in threads:
            t.join(max(0.0, args.deadline - (time.monotonic() - t0)))
        wall = time.monotonic() - t0
        alive = sum(t.is_alive() for t in threads)
    with sqlite3.connect(db) as c:
        stored = c.execute("SELECT COUNT(*) FROM votes").fetchone()[0]
        distinct = c.execute("SELECT COUNT(*) FROM (SELECT DISTINCT viewer_id, position FROM votes)").fetchone()[0]
        viewers = c.execute("SELECT COUNT(*) FROM viewers").fetchone()[0]
    sent = sum(len(v) for v in cast.values())
    log = (out / "server.log").read_text()
    summary = {
        "viewers": args.viewers,
        "votes_sent": sent,
        "votes_stored": stored,
        "distinct_pairs_voted": distinct,
        "viewers_stored": viewers,
        "errors": errors[:10],
        "unfinished": alive,
        "server_tracebacks": log.count("Traceback"),
        "wall_s": round(wall, 2),
        "votes_per_s": round(stored / wall, 1),
        "viewer_s_median": round(sorted(spans.values())[len(spans) // 2], 2) if spans else None,
        "viewer_s_max": round(max(spans.values()), 2) if spans else None,
    }
    ok = (
        not errors
        and not alive
        and sent == stored == distinct
        and stored == args.viewers * (min(args.pairs, len(d.sentences)) + (args.attention if d.has_reference else 0))
        and summary["server_tracebacks"] == 0
    )
    summary["ok"] = ok
    (out / "load.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

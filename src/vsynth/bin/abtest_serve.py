"""Serve an A/B test (the test.json of steps/package_abtest.sh) to viewers: one command, with the
host, port and vote database as options. Votes go to SQLite in WAL mode and survive restarts; the
server refuses to start when a video no longer matches its hash in the definition.

  python -m vsynth.bin.abtest_serve --host 127.0.0.1 --port 8000 --db exp/abtest/votes.sqlite exp/abtest/test.json

Viewers open http://<host>:<port>/; the results are at /results and the votes at /export.csv."""

import argparse
import logging
import sys

from vsynth.abtest import definition
from vsynth.abtest.app import Settings, create_app


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for every interface)")
    parser.add_argument("--port", type=int, default=8000, help="port to listen on")
    parser.add_argument("--db", required=True, help="the vote database (SQLite; created where absent)")
    parser.add_argument("--pairs", type=int, default=20, help="pairs per viewer")
    parser.add_argument(
        "--attention",
        type=int,
        default=0,
        help="attention checks per viewer: the real video beside a system (needs --reference true when packaging)",
    )
    parser.add_argument("--no-preference", action="store_true", help='offer "no preference" as an answer')
    parser.add_argument(
        "--no-require-play", action="store_true", help="let viewers answer before the pair has played through once"
    )
    parser.add_argument("--admin-key", default=None, help="where set, /results and /export.csv need ?key=<it>")
    parser.add_argument(
        "--keep-failed", action="store_true", help="keep viewers who failed an attention check in the results"
    )
    parser.add_argument("--threads", type=int, default=8, help="server threads")
    parser.add_argument("definition", help="test.json")
    return parser


def main(argv=None) -> int:
    from waitress import serve

    args = get_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    d = definition.load(args.definition)  # every video hashed: a changed one stops the server here
    settings = Settings(
        n_pairs=args.pairs,
        attention=args.attention,
        allow_none=args.no_preference,
        require_play=not args.no_require_play,
        admin_key=args.admin_key,
        exclude_failed=not args.keep_failed,
    )
    app = create_app(d, args.db, settings)
    print(
        f"abtest_serve: {d.name}: {len(d.sentences)} sentences, systems {', '.join(d.systems)}; votes in {args.db}; "
        f"serving on http://{args.host}:{args.port}/",
        file=sys.stderr,
        flush=True,
    )
    serve(app, host=args.host, port=args.port, threads=args.threads, ident="vsynth-abtest")
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

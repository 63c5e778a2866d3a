"""Serve a viewing test (the test.json of steps/package_abtest.sh: A/B, MOS or intelligibility) to
viewers: one command, with the host, port and vote database as options. Votes go to SQLite in WAL
mode and survive restarts; the server refuses to start when a video no longer matches its hash in
the definition, and on a public address without an admin key (unless --open-results).

  python -m vsynth.bin.abtest_serve --host 127.0.0.1 --port 8000 --db exp/abtest/votes.sqlite exp/abtest/test.json

Viewers open http://<host>:<port>/; the results are at /results?key=<key> and the votes at
/export.csv?key=<key>. The server's limits (connections, slow clients, bodies; vsynth.abtest.server)
and the viewers' rate limits are options; docs/abtest.md says how to put it behind TLS."""

import argparse
import logging
import os
import secrets
import sys

from vsynth.abtest import definition
from vsynth.abtest.app import Settings, create_app, is_loopback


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
    parser.add_argument(
        "--admin-key",
        default=os.environ.get("VSYNTH_ABTEST_ADMIN_KEY"),
        help="the key of /results and /export.csv (?key=<it> or an X-Admin-Key header): 16-128 URL-safe "
        "characters; 'auto' makes one and prints it (default: $VSYNTH_ABTEST_ADMIN_KEY, else none)",
    )
    parser.add_argument(
        "--open-results", action="store_true", help="serve the results without a key even on a public address"
    )
    parser.add_argument(
        "--keep-failed", action="store_true", help="keep flagged viewers (failed checks, too fast, ...) in the results"
    )
    parser.add_argument(
        "--secure-cookies", action="store_true", help="Secure cookies (behind TLS that the server cannot see)"
    )
    parser.add_argument(
        "--trusted-proxy", default=None, help="the reverse proxy's address: client addresses from X-Forwarded-For"
    )
    parser.add_argument("--client-viewers", type=int, default=10, help="new viewers per client per --client-window")
    parser.add_argument("--client-window", type=float, default=600.0, help="seconds (see --client-viewers)")
    parser.add_argument(
        "--viewers-per-minute", type=int, default=60, help="new viewers per minute overall (0: no limit)"
    )
    parser.add_argument("--threads", type=int, default=8, help="server threads")
    parser.add_argument("--connections", type=int, default=2000, help="open connections at most")
    parser.add_argument("--per-client", type=int, default=32, help="open connections from one address at most")
    parser.add_argument("--idle-timeout", type=int, default=15, help="seconds before an idle connection is closed")
    parser.add_argument(
        "--request-timeout", type=float, default=10.0, help="seconds a request may take to arrive (slow clients)"
    )
    parser.add_argument("definition", help="test.json")
    return parser


def main(argv=None) -> int:
    from vsynth.abtest.server import Limits, create_server

    args = get_parser().parse_args(argv)
    key = args.admin_key
    if key == "auto":
        key = secrets.token_urlsafe(24)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    d = definition.load(args.definition)  # every video hashed: a changed one stops the server here
    settings = Settings(
        n_pairs=args.pairs,
        attention=args.attention,
        allow_none=args.no_preference,
        require_play=not args.no_require_play,
        admin_key=key,
        open_results=args.open_results,
        public=not is_loopback(args.host),
        exclude_failed=not args.keep_failed,
        secure_cookies=args.secure_cookies,
        client_viewers=args.client_viewers,
        client_window=args.client_window,
        viewers_per_minute=args.viewers_per_minute,
    )
    settings.check()  # before the database is touched
    app = create_app(d, args.db, settings)
    limits = Limits(
        connections=args.connections,
        per_client=args.per_client,
        idle_timeout=args.idle_timeout,
        request_timeout=args.request_timeout,
        threads=args.threads,
    )
    server = create_server(app, args.host, args.port, limits, args.trusted_proxy)
    print(
        f"abtest_serve: {d.name} ({d.mode}): {len(d.sentences)} sentences, systems {', '.join(d.systems)}; votes in "
        f"{args.db}; serving on http://{args.host}:{args.port}/",
        file=sys.stderr,
        flush=True,
    )
    if args.admin_key == "auto":
        print(f"abtest_serve: results at http://{args.host}:{args.port}/results?key={key}", file=sys.stderr, flush=True)
    elif key is None:
        print(
            "abtest_serve: WARNING: no admin key: the results are open to anyone who can reach the server",
            file=sys.stderr,
            flush=True,
        )
    try:
        server.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    from vsynth.utils.cli import run_main

    run_main(main)

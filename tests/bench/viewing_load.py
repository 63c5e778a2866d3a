"""A viewing test's server under the load of a public panel (issue 47), measured: the server as its
own command with its default limits; --browsers real headless Chromium viewers left on their
first trial; then at once --slow slowloris clients (each on its own loopback address, a header line
every 2 s, never finishing, reconnecting whenever the server closes them) and --keepalive
browser-equivalent clients (two HTTP/1.1 keep-alive connections each, the start page and a video
fetched, then held idle, as Chromium holds them); and while all of them are connected,
--new-viewers new viewers, one after another, each timed from the start page through Start to
their first trial and its video (plain HTTP), and one more in a fresh Chromium (the page's own
navigation timing). Prints and writes <out>/viewing_load.json.

  python tests/bench/viewing_load.py --slow 150 --keepalive 100 --browsers 10 exp/abtest/test.json /tmp/viewing_load"""

from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

from vsynth.abtest import definition
from vsynth.abtest.simulate import (
    HttpViewer,
    KeepAliveBrowser,
    Server,
    browser_available,
    chromium,
    fresh_database,
    slow_client,
)


def established(port: int) -> int:
    """Established TCP connections to the server's port (from /proc/net/tcp)."""
    n = 0
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        f = line.split()
        if f[3] == "01" and int(f[1].split(":")[1], 16) == port:
            n += 1
    return n


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--slow", type=int, default=150)
    parser.add_argument("--keepalive", type=int, default=100)
    parser.add_argument("--browsers", type=int, default=10)
    parser.add_argument("--new-viewers", type=int, default=20)
    parser.add_argument("--hold", type=float, default=40, help="seconds the slow clients keep trickling")
    parser.add_argument("definition")
    parser.add_argument("out")
    args = parser.parse_args()
    out = Path(args.out)
    db = fresh_database(out)
    d = definition.load(args.definition)
    video = f"/video/{next(iter(d.sentences[0].videos.values())).sha256}.mp4"
    result: dict = {"slow": args.slow, "keepalive": args.keepalive, "browsers": args.browsers}
    drivers = []
    with Server(args.definition, db, [], log=out / "server.log") as srv:
        why = browser_available()
        if args.browsers and why:
            print(f"viewing_load: no real browsers: {why}")
        elif args.browsers:
            for _ in range(args.browsers):
                dr = chromium()
                dr.get(srv.url + "/")
                dr.find_element("id", "start").click()
                drivers.append(dr)
        result["connections_of_browsers"] = established(srv.port)
        until = time.monotonic() + args.hold
        spans: list = []

        def persistent(source: str) -> None:
            while time.monotonic() < until:
                slow_client(srv.url, source, 2.0, until, spans)

        slow = [
            threading.Thread(target=persistent, args=(f"127.0.{2 + k // 250}.{1 + k % 250}",)) for k in range(args.slow)
        ]
        for t in slow:
            t.start()
        time.sleep(1)
        held = [
            KeepAliveBrowser(srv.url, video, source=f"127.1.{k // 250}.{1 + k % 250}") for k in range(args.keepalive)
        ]
        result["connections_open"] = established(srv.port)
        times = []
        for k in range(args.new_viewers):
            v = HttpViewer(srv.url, source=f"127.3.0.{1 + k}")
            t0 = time.monotonic()
            status, _ = v.request("/")
            page = time.monotonic() - t0
            v.start()  # POST /start -> the first trial's page
            v.request(v.next()["trial"]["left"])
            times.append((page, time.monotonic() - t0, status))
        result["new_viewer_start_page_s"] = {
            "median": round(sorted(x[0] for x in times)[len(times) // 2], 3),
            "max": round(max(x[0] for x in times), 3),
        }
        result["new_viewer_to_first_trial_and_video_s"] = {
            "median": round(sorted(x[1] for x in times)[len(times) // 2], 3),
            "max": round(max(x[1] for x in times), 3),
        }
        result["new_viewer_statuses"] = sorted({x[2] for x in times})
        result["connections_open_after"] = established(srv.port)
        if not why:
            dr = chromium()
            try:
                dr.get(srv.url + "/")
                nav = dr.execute_script(
                    "const n = performance.getEntriesByType('navigation')[0]; return [n.responseEnd, n.loadEventEnd]"
                )
                result["chromium_new_viewer_page_ms"] = {"response_end": round(nav[0]), "load_end": round(nav[1])}
            finally:
                dr.quit()
        for dr in drivers:
            dr.quit()
        time.sleep(20)  # the keep-alive clients idle past the server's idle timeout
        result["keepalive_still_open_after_20s"] = sum(b.alive() for b in held)
        for t in slow:
            t.join(args.hold + 30)
        result["slow_connections"] = {
            "made": len(spans),
            "longest_s": round(max((x for x in spans if x is not None), default=0), 2),
            "refused": sum(x is None for x in spans),
        }
        for b in held:
            b.close()
    log = (out / "server.log").read_text()
    result["server_tracebacks"] = log.count("Traceback")
    (out / "viewing_load.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

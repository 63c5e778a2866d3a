"""Load benchmark of the HTTP service (issue 42's goal): ``vsynth serve`` on loopback, N concurrent
clients for a while, each request one of the kinds below in turn; per kind the count, errors, p50
and p95 latency; the server's resident memory after the first minute and at the end.

  .venv/bin/python tests/bench/service_load.py exp/package [--clients 20] [--seconds 120] [--workers 2]
      [--wav speech.wav --transcript "..."]

Kinds: text -> JSON (landmarks, visemes, curves at 30 fps); text -> mp4; with --wav, a recording and
its transcript -> JSON. Any answer but 200 counts as an error (a 503 too: --queue is set to hold
every client). Prints a markdown table; the figures of record are in docs/speed.md.
"""

import argparse
import json
import statistics
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

TEXTS = ["bin blue at f two now", "place red in a one soon", "lay green by z nine again",
         "set white with p six please", "Call me at 3 pm on May 5th."]


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("package")
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--wav")
    ap.add_argument("--transcript")
    args = ap.parse_args()
    vsynth = str(Path(sys.executable).with_name("vsynth"))
    server = subprocess.Popen([vsynth, "serve", "--model", args.package, "--port", "0", "--workers", str(args.workers),
                               "--queue", str(args.clients), "--log-file", "/dev/null"],
                              stdout=subprocess.PIPE, text=True)
    url = None
    while url is None:
        line = server.stdout.readline()
        if not line:
            raise SystemExit("vsynth serve did not start")
        if "listening on " in line:
            url = line.rsplit("listening on ", 1)[1].strip()
    kinds = {
        "text->json": (json.dumps({"text": None, "fps": 30}), "application/json", ""),
        "text->mp4": (json.dumps({"text": None, "format": "mp4"}), "application/json", ""),
    }
    wav = Path(args.wav).read_bytes() if args.wav else None
    if wav is not None:
        kinds["audio->json"] = (wav, "audio/wav", "?transcript=" + urllib.request.quote(args.transcript or ""))
    names = list(kinds)
    lat = {k: [] for k in names}
    errors = {k: 0 for k in names}
    stop = time.time() + args.seconds
    lock = threading.Lock()

    def client(c: int) -> None:
        n = c
        while time.time() < stop:
            kind = names[n % len(names)]
            body, ctype, query = kinds[kind]
            if ctype == "application/json":
                body = body.replace("null", json.dumps(TEXTS[n % len(TEXTS)]), 1).encode()
            req = urllib.request.Request(f"{url}/v1/animate{query}", data=body, headers={"Content-Type": ctype})
            t = time.perf_counter()
            ok = False
            try:
                with urllib.request.urlopen(req, timeout=120) as r:
                    r.read()
                    ok = r.status == 200
            except (urllib.error.URLError, OSError):
                ok = False
            with lock:
                (lat[kind].append(time.perf_counter() - t) if ok else None)
                errors[kind] += not ok
            n += 1

    threads = [threading.Thread(target=client, args=(c,)) for c in range(args.clients)]
    for t in threads:
        t.start()
    time.sleep(min(60.0, args.seconds))
    mem_first = rss_mb(server.pid)
    for t in threads:
        t.join()
    mem_end = rss_mb(server.pid)
    server.terminate()
    server.wait(timeout=30)
    print(f"| {args.clients} clients, {args.seconds:g} s, {args.workers} synthesis threads | requests | errors | "
          "p50 (ms) | p95 (ms) |")
    print("|---|---|---|---|---|")
    for k in names:
        xs = sorted(lat[k])
        p50 = 1000 * statistics.median(xs) if xs else float("nan")
        p95 = 1000 * xs[int(0.95 * (len(xs) - 1))] if xs else float("nan")
        print(f"| {k} | {len(xs) + errors[k]} | {errors[k]} | {p50:.0f} | {p95:.0f} |")
    print(f"\nserver memory (RSS): {mem_first:.0f} MB after the first minute, {mem_end:.0f} MB at the end "
          f"({100 * (mem_end / mem_first - 1):+.1f}%)")
    return 1 if sum(errors.values()) else 0


if __name__ == "__main__":
    sys.exit(main())

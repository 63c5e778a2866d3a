"""Slow clients (the slow-loris attack) against the project's two web servers: the model service
(`vsynth serve`, FastAPI on uvicorn) with its request deadline and with the deadline off (what
uvicorn alone does), and the viewing tests' server (`vsynth.bin.abtest_serve`, Flask on waitress,
docs/abtest.md). --clients connections, each from its own loopback address, send a request line and
then one header line every --interval seconds for --hold seconds; meanwhile a normal request is
timed every second. Prints, per server, how many of the slow connections the server closed, the
longest one held, and the normal requests' latency (median, max) and failures.

  python tests/bench/slow_clients.py --clients 100 --hold 40 exp/package exp/abtest/test.json /tmp/slow_clients"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

from vsynth.abtest.simulate import Server, fresh_database, slow_client


def attack(url: str, health: str, clients: int, interval: float, hold: float) -> dict:
    until = time.monotonic() + hold
    spans: list = []
    threads = [threading.Thread(target=slow_client, args=(url, f"127.0.{2 + k // 250}.{1 + k % 250}", interval,
                                                        until, spans)) for k in range(clients)]
    for t in threads:
        t.start()
    time.sleep(1)
    latency, failed = [], 0
    while time.monotonic() < until - 1:
        t0 = time.monotonic()
        try:
            with urllib.request.urlopen(health, timeout=10) as r:
                r.read()
            latency.append(time.monotonic() - t0)
        except OSError:
            failed += 1
        time.sleep(1)
    for t in threads:
        t.join(hold + 30)
    made = [s for s in spans if s is not None]
    return {
        "slow_connections": clients,
        "refused_at_once": sum(s is None for s in spans),
        "closed_by_server": sum(s < hold - 0.5 for s in made),
        "held_to_the_end": sum(s >= hold - 0.5 for s in made),
        "longest_s": round(max(made, default=0), 1),
        "normal_requests": len(latency) + failed,
        "normal_failed": failed,
        "normal_median_ms": round(1000 * sorted(latency)[len(latency) // 2], 1) if latency else None,
        "normal_max_ms": round(1000 * max(latency), 1) if latency else None,
    }


def service(package: str, timeout: float, out: Path):
    proc = subprocess.Popen([sys.executable, "-m", "vsynth.cli", "serve", "--model", package, "--port", "0",
                             "--request-timeout", str(timeout), "--log-file", str(out / f"service_{timeout:g}.log")],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in proc.stdout:
        if "listening on " in line:
            return proc, line.rsplit("listening on ", 1)[1].strip()
    raise RuntimeError(f"vsynth serve exited {proc.wait()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, default=100)
    parser.add_argument("--interval", type=float, default=2.0)
    parser.add_argument("--hold", type=float, default=40.0)
    parser.add_argument("--service-timeout", type=float, default=10.0, help="the service's --request-timeout")
    parser.add_argument("package")
    parser.add_argument("definition")
    parser.add_argument("out")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, timeout in ((f"vsynth serve, --request-timeout {args.service_timeout:g}", args.service_timeout),
                          ("vsynth serve, deadline off (uvicorn alone)", 1e9)):
        proc, url = service(args.package, timeout, out)
        try:
            results[name] = attack(url, url + "/healthz", args.clients, args.interval, args.hold)
        finally:
            proc.terminate()
            proc.wait(30)
    with Server(args.definition, fresh_database(out), [], log=out / "abtest.log") as srv:
        results["A/B server (waitress, --request-timeout 10)"] = attack(srv.url, srv.url + "/", args.clients,
                                                                        args.interval, args.hold)
    keys = list(next(iter(results.values())))
    print("| server | " + " | ".join(k.replace("_", " ") for k in keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, r in results.items():
        print(f"| {name} | " + " | ".join(str(r[k]) for k in keys) + " |")
    (out / "slow_clients.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

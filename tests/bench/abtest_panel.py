"""A simulated viewer panel for the A/B test (stage 14), through the real page in headless Chromium:
the server is started as its own command on a free local port, and each scripted viewer starts
the test, presses Play, waits until the pair has played through, and answers, with a planted
preference: --viewer-share of the viewers choose the planted system with probability --p in each
pair, the others choose the other system with that probability, and all choose the real video in
each attention check. The analysis should recover the planted share of votes within its 95%
interval, and the planted viewers by majority wins. Screenshots of the start page, a pair and the
results page are kept.

  python tests/bench/abtest_panel.py --system PHDV_matched --viewers 15 --pairs 20 --p 0.8 \
      exp/abtest/test.json exp/abtest/panel        # every viewer chooses PHDV_matched 80% of the time
  python tests/bench/abtest_panel.py --system PHDV_matched --viewer-share 0.8 --p 0.8 \
      exp/abtest/test.json exp/abtest/panel_viewers   # 12 of 15 viewers prefer it (the seed's figure)

Writes <out>/{votes.sqlite,votes.csv,results/{RESULTS.md,results.json,preference.png},
screenshots/{start,pair,results}.png,panel.json}."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from vsynth.abtest import definition
from vsynth.abtest.simulate import (
    Preference,
    Server,
    browser_available,
    browser_viewer,
    chromium,
    fresh_database,
    systems_by_hash,
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", required=True, help="the planted preferred system")
    parser.add_argument("--viewers", type=int, default=15)
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--attention", type=int, default=1)
    parser.add_argument("--p", type=float, default=0.8, help="planted probability of choosing --system")
    parser.add_argument(
        "--viewer-share",
        type=float,
        default=1.0,
        help="share of the viewers with the planted taste; the others prefer the other system "
        "with the same --p (1: every viewer; 0.8 plants the seed's 80%% of viewers)",
    )
    parser.add_argument("--parallel", type=int, default=3, help="browsers at once")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("definition")
    parser.add_argument("out")
    args = parser.parse_args()
    why = browser_available()
    if why:
        print(f"abtest_panel: cannot run: {why}", file=sys.stderr)
        return 1
    out = Path(args.out)
    db = fresh_database(out)
    shots = out / "screenshots"
    shots.mkdir(exist_ok=True)
    d = definition.load(args.definition)
    if args.system not in d.systems:
        raise SystemExit(f"abtest_panel: {args.system} is not a system of {args.definition} ({d.systems})")
    systems_of = systems_by_hash(d)
    t0 = time.monotonic()
    with Server(
        args.definition,
        db,
        ["--pairs", str(args.pairs), "--attention", str(args.attention), "--client-viewers", "0"],  # all on loopback
        log=out / "server.log",
    ) as srv:
        n_planted = round(args.viewer_share * args.viewers)
        other = next(s for p in d.pairs if args.system in p for s in p if s != args.system)

        def viewer(k: int) -> tuple[int, float]:
            taste = Preference(args.system if k < n_planted else other, args.p)
            driver = chromium()
            try:
                t = time.monotonic()
                n = browser_viewer(
                    driver,
                    srv.url,
                    systems_of,
                    taste,
                    seed=args.seed + k,
                    max_trials=args.pairs + args.attention + 1,
                    timeout=120,
                    screenshots=shots if k == 0 else None,
                    think=(0.5, 1.5),  # a person's pause: answering at once is flagged too-fast
                )
                return n, time.monotonic() - t
            finally:
                driver.quit()

        with ThreadPoolExecutor(args.parallel) as pool:
            done = list(pool.map(viewer, range(args.viewers)))
        driver = chromium(1100, 1500)
        try:
            driver.get(srv.url + "/results")
            time.sleep(1.0)
            driver.save_screenshot(str(shots / "results.png"))
        finally:
            driver.quit()
    wall = time.monotonic() - t0
    subprocess.run(
        [
            sys.executable,
            "-m",
            "vsynth.bin.abtest_analyse",
            "--csv",
            str(out / "votes.csv"),
            args.definition,
            str(db),
            str(out / "results"),
        ],
        check=True,
    )
    r = json.loads((out / "results" / "results.json").read_text())
    pair = next(p for p in r["pairs"] if args.system in (p["a"], p["b"]))
    q = pair["pooled"]
    share = q["share"] if pair["a"] == args.system else 1 - q["share"]
    lo, hi = q["ci95"] if pair["a"] == args.system else [1 - q["ci95"][1], 1 - q["ci95"][0]]
    summary = {
        "viewers": args.viewers,
        "votes": sum(n for n, _ in done),
        "seconds_per_viewer": sum(s for _, s in done) / len(done),
        "wall_s": wall,
        "planted": args.p,
        "planted_viewers": n_planted,
        "planted_share_of_votes": (n_planted * args.p + (args.viewers - n_planted) * (1 - args.p)) / args.viewers,
        "recovered": share,
        "ci95": [lo, hi],
        "p": q["p"],
        "planted_within_ci": None,
        "viewers_preferring": pair["viewers"][args.system],
        "attention": r["attention"],
    }
    summary["planted_within_ci"] = lo <= summary["planted_share_of_votes"] <= hi
    (out / "panel.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    return 0 if summary["planted_within_ci"] else 2


if __name__ == "__main__":
    sys.exit(main())

"""The viewing tests as a lab would put them on the open internet (issue 47): stimuli that size,
duration or bitrate cannot tell apart, the noise of the intelligibility test, the MOS and
intelligibility modes (assignments, analysis by hand, intervals that cover a planted effect), and
the real server (its own command on a free local port, started and stopped here) against slow
clients and a hundred browser-like clients, a replay of a ballot-stuffing attack, and a simulated
panel of each mode."""

from __future__ import annotations

import random
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_abtest import _package

from vsynth.abtest import analysis, definition, stimuli
from vsynth.abtest.assign import assign, viewer_seed
from vsynth.abtest.simulate import (
    HttpViewer,
    KeepAliveBrowser,
    Preference,
    Server,
    browser_available,
    browser_viewer,
    chromium,
    http_panel_viewer,
    slow_client,
    systems_by_hash,
)


def _run(threads: list[threading.Thread], timeout: float = 180) -> None:
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout)
    assert not any(t.is_alive() for t in threads)


def test_stimuli_cannot_be_told_apart_by_size_duration_or_bitrate(tmp_path):
    from vsynth.aam.render import write_video

    rng = np.random.default_rng(0)
    n, size = 30, (96, 64)
    easy = [np.full((64, 96, 3), 90, np.uint8) for _ in range(n)]  # a flat picture: a render's background
    hard = [rng.integers(0, 255, (64, 96, 3), dtype=np.uint8) for _ in range(n)]  # noise: a camera's detail
    voice = (3000 * np.sin(np.arange(19200) / 16000 * 2 * np.pi * 180)).astype(np.int16)
    profile = stimuli.Profile(*size, 25.0, video_kbps=600)
    for name, frames in (("easy", easy), ("hard", hard)):
        stimuli.encode(tmp_path / f"{name}.mp4", frames, voice, profile)
        write_video(tmp_path / f"{name}_crf.mp4", frames, 25, voice, 16000)  # the renderer's own encoding
    sizes = {p.stem: p.stat().st_size for p in tmp_path.glob("*.mp4")}
    assert sizes["hard_crf"] > 5 * sizes["easy_crf"], sizes  # what the attention check's size gave away
    assert abs(sizes["hard"] - sizes["easy"]) < 0.03 * sizes["easy"], sizes  # constant bitrate: padded
    assert definition.video_duration(tmp_path / "easy.mp4") == definition.video_duration(tmp_path / "hard.mp4")
    # a packaged test: every stimulus of a sentence the same frame count and the same size
    d = definition.load(_package(tmp_path / "pkg", "ab", 4))
    for s in d.sentences:
        got = {k: v.path.stat().st_size for k, v in s.videos.items()}
        assert len(set(got.values())) == 1, (s.utt, got)  # padded to one size
        assert len({v.duration for v in s.videos.values()}) == 1
        assert all("reference" not in v.path.name for v in s.videos.values())  # served by hash anyway


def test_speech_shaped_noise_babble_and_mixing_at_a_set_snr():
    rng = np.random.default_rng(1)
    rate = 16000
    t = np.arange(2 * rate) / rate
    # a "voice": harmonics of 150 Hz falling off with frequency, switching on and off like syllables
    speech = sum(np.sin(2 * np.pi * 150 * k * t) / k for k in range(1, 20)) * (np.sin(2 * np.pi * 3 * t) > 0)
    speech = np.concatenate([np.zeros(rate // 2), speech, np.zeros(rate // 2)])
    speech = (8000 * speech / np.abs(speech).max()).astype(np.int16)
    spectrum = stimuli.long_term_spectrum([speech])
    noise = stimuli.speech_shaped_noise(spectrum, len(speech), rng)
    assert np.sqrt(np.mean(noise**2)) == pytest.approx(1.0, abs=1e-6)
    # its long-term spectrum follows the speech's (in 1/3-octave-like bands above 100 Hz)
    got = stimuli.long_term_spectrum([(noise * 3000).astype(np.int16)])
    freqs = np.fft.rfftfreq(512, 1 / rate)
    edges = np.geomspace(100, 7000, 16)
    band = [(freqs >= a) & (freqs < b) for a, b in zip(edges, edges[1:])]
    a = np.log([spectrum[m].mean() for m in band])
    b = np.log([got[m].mean() for m in band])
    assert np.corrcoef(a, b)[0, 1] > 0.9
    for snr in (-9, -6, -3, 0):
        mixed = stimuli.mix(speech, noise, snr, rate)
        assert stimuli.measured_snr(speech, mixed, rate) == pytest.approx(snr, abs=0.3)
        assert 20 * np.log10(np.sqrt(np.mean((mixed / 32768.0) ** 2))) == pytest.approx(-26, abs=0.5)
    clean = stimuli.mix(speech, None, None, rate)
    assert np.corrcoef(clean.astype(float), speech.astype(float))[0, 1] > 0.999
    others = [np.roll(speech, k * 777) for k in range(8)]
    bab = stimuli.babble(others, len(speech), rng, talkers=6)
    assert np.sqrt(np.mean(bab**2)) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="needs 6 other recordings"):
        stimuli.babble(others[:3], 100, rng)


def _mode_definition(root: Path, mode: str, n: int = 6, video: bool = False) -> definition.Definition:
    """A MOS or intelligibility definition over placeholder files (video: tiny real mp4s)."""
    from conftest import make_video

    texts = {
        f"u{k:02d}": f"bin blue at {'bcdfgjklmn'[k % 10]} {definition.GRID_DIGITS[k % 10]} please" for k in range(n)
    }
    keys = ["A", "B"]
    if mode == "intelligibility":
        keys = [definition.stimulus(c, x) for c in ("A", "B", "reference", "audio") for x in (-9, -6, -3)]
        keys.append(definition.stimulus("reference", "clean"))
    files: dict[str, dict[str, Path]] = {}
    for i, key in enumerate([*keys, "reference"] if mode == "mos" else keys):
        for u in texts:
            p = root / "v" / key.replace("@", "_") / f"{u}.mp4"
            if video:
                make_video(p, seconds=0.4, seed=1000 * i + int(u[1:]), with_audio=True)
            else:
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(f"{key}{u}".encode())
            files.setdefault(key, {})[u] = p
    ref = files.pop("reference") if mode == "mos" else None
    definition.build(
        root / "test.json",
        files,
        texts,
        reference=ref,
        mode=mode,
        systems=["A", "B"],
        snrs=[-9, -6, -3],
        seed=3,
        durations=video,
    )
    return definition.load(root / "test.json")


def test_mos_and_intelligibility_assignments(tmp_path):
    mos = _mode_definition(tmp_path / "mos", "mos")
    for v in range(1, 30):
        trials = assign(mos, viewer_seed(mos.seed, v), 4)
        assert len(trials) == 4 * 3 and all(t.right is None for t in trials)
        assert sorted({t.left for t in trials}) == ["A", "B", "reference"]
        for u in {t.utt for t in trials}:
            assert sorted(t.left for t in trials if t.utt == u) == ["A", "B", "reference"]
        assert all(a.utt != b.utt for a, b in zip(trials, trials[1:]))  # no sentence twice in a row
    intel = _mode_definition(tmp_path / "intel", "intelligibility", n=12)
    cells = {(c, x) for c in intel.conditions for x in intel.snrs}
    assert len(cells) == 12
    met = {}
    for v in range(1, 13):  # twelve viewers in a row: every sentence in every cell once
        trials = assign(intel, viewer_seed(intel.seed, v), 12, attention=1, number=v)
        tests = [t for t in trials if t.kind == "test"]
        assert len({t.utt for t in tests}) == 12  # each sentence once
        assert {(t.left, t.snr) for t in tests} == cells  # every cell, once each, for a viewer who sees all 12
        checks = [t for t in trials if t.kind == "attention"]
        assert len(checks) == 1 and checks[0].left == "reference" and checks[0].snr == "clean"
        for t in tests:
            met.setdefault(t.utt, set()).add((t.left, t.snr))
    assert all(m == cells for m in met.values())


def _mos_row(viewer, utt, system, rating, kind="test"):
    return {
        "viewer": viewer,
        "kind": kind,
        "utt": utt,
        "chosen": system,
        "choice": str(rating),
        "left_system": system,
        "right_system": None,
    }


def test_mos_and_intelligibility_analysis_by_hand():
    rows = []
    # viewer 1: s1 ref 5, A 4, B 2; s2 ref 4, A 4, B 3  -> DV A: 4, 5 (mean 4.5); B: 2, 4 (3)
    # viewer 2: s1 ref 5, A 3, B 3                        -> DV A: 3; B: 3
    # viewer 3: s1 ref 4, A 4, B 1                        -> DV A: 5; B: 2
    for v, utt, ratings in ((1, "s1", (5, 4, 2)), (1, "s2", (4, 4, 3)), (2, "s1", (5, 3, 3)), (3, "s1", (4, 4, 1))):
        for s, x in zip(("reference", "A", "B"), ratings):
            rows.append(_mos_row(v, utt, s, x))
    r = analysis.analyse(rows, mode="mos", systems=["A", "B"])
    assert r["excluded"] == [] and r["attention"]["checks"] == 4 and r["attention"]["passed"] == 4
    from scipy.stats import t as student

    def ci(xs):
        m, sd = np.mean(xs), np.std(xs, ddof=1)
        h = student.ppf(0.975, len(xs) - 1) * sd / np.sqrt(len(xs))
        return m, m - h, m + h

    # MOS over viewers' means: A (4, 3, 4); DMOS A (4.5, 3, 5); B (3, 3, 2); A - B (1.5, 0, 3)
    for got, xs in ((r["mos"]["A"], [4, 3, 4]), (r["dmos"]["A"], [4.5, 3, 5]), (r["dmos"]["B"], [3, 3, 2])):
        m, lo, hi = ci(xs)
        assert got["mean"] == pytest.approx(m) and got["ci95"] == pytest.approx([lo, hi]) and got["n"] == 3
    d = r["differences"][0]
    assert (d["a"], d["b"]) == ("A", "B") and d["mean"] == pytest.approx(1.5)
    tt = 1.5 / (1.5 / np.sqrt(3))
    assert d["p"] == pytest.approx(2 * student.sf(tt, 2))
    assert "| A | 3 | 4 | 3.67 |" in analysis.markdown(r, "t")
    # a viewer who rates the real recording Bad fails the check and is left out
    bad = rows + [_mos_row(4, "s1", "reference", 1), _mos_row(4, "s1", "A", 5), _mos_row(4, "s1", "B", 5)]
    r4 = analysis.analyse(bad, mode="mos", systems=["A", "B"])
    assert r4["quality"]["per_viewer"] == {"4": ["failed-check"]} and r4["dmos"]["A"]["n"] == 3
    assert r4["all_viewers"]["dmos"]["A"]["n"] == 4

    # intelligibility: keyword accuracy per cell and the benefit kept
    def irow(v, cond, snr, correct, kind="test"):
        return {
            "viewer": v,
            "kind": kind,
            "utt": f"u{v}{cond}{snr}",
            "chosen": cond,
            "snr": snr,
            "correct": correct,
            "choice": "a1",
            "left_system": cond,
            "right_system": None,
        }

    rows = []
    for v in (1, 2):
        rows += [irow(v, "audio", -6, 0), irow(v, "reference", -6, 2), irow(v, "A", -6, 1)]
        rows += [irow(v, "audio", -3, 1), irow(v, "reference", -3, 2), irow(v, "A", -3, 2)]
    rows.append(irow(2, "reference", "clean", 0, kind="attention"))  # viewer 2 fails the check
    r = analysis.analyse(
        rows,
        mode="intelligibility",
        systems=["A"],
        conditions=["A", "reference", "audio"],
        snrs=[-6, -3],
        exclude_failed=False,
    )
    acc = r["accuracy"]
    assert acc["A"]["-6"]["accuracy"] == 0.5 and acc["audio"]["-3"]["accuracy"] == 0.5
    assert acc["A"]["all"]["accuracy"] == 0.75 and acc["reference"]["all"]["trials"] == 4
    # (A - audio) / (real - audio): at -6 dB (0.5 - 0) / (1 - 0); at -3 dB (1 - 0.5) / (1 - 0.5)
    assert r["benefit"]["A"]["-6"]["kept"] == pytest.approx(0.5)
    assert r["benefit"]["A"]["-3"]["kept"] == pytest.approx(1.0)
    assert r["benefit"]["A"]["all"]["kept"] == pytest.approx((0.75 - 0.25) / (1 - 0.25))
    assert r["quality"]["per_viewer"] == {"2": ["failed-check"]}
    assert "| A | 0.500" in analysis.markdown(r, "t")


def _simulate_mos(rng, viewers=20, sentences=6, true=None):
    true = true or {"reference": 4.2, "A": 3.6, "B": 2.9}
    rows = []
    for v in range(1, viewers + 1):
        bias = rng.normal(0, 0.4)
        for k in range(sentences):
            u = f"s{k}"
            ease = rng.normal(0, 0.3)
            for s, m in true.items():
                x = int(np.clip(np.round(m + bias + ease + rng.normal(0, 0.6)), 1, 5))
                rows.append(_mos_row(v, u, s, x))
    return rows


def _simulate_intelligibility(rng, viewers=24, trials=12, p=None):
    p = p or {"audio": 0.3, "reference": 0.85, "A": 0.65, "B": 0.45}
    rows = []
    conds = list(p)
    for v in range(1, viewers + 1):
        skill = rng.normal(0, 0.08)
        for k in range(trials):
            c = conds[(v + k) % len(conds)]
            q = float(np.clip(p[c] + skill, 0.02, 0.98))
            rows.append(
                {
                    "viewer": v,
                    "kind": "test",
                    "utt": f"u{k}",
                    "chosen": c,
                    "snr": -6.0,
                    "correct": int(rng.random() < q) + int(rng.random() < q),
                    "choice": f"{'bcdfg'[k % 5]}{(3 * k + v) % 10}",
                    "left_system": c,
                    "right_system": None,
                }
            )
    return rows


def test_intervals_cover_a_planted_effect_at_their_level():
    """Simulated panels (viewers with their own bias or skill, sentences with their own ease): the
    95% intervals of the DMOS difference and of keyword accuracy cover the planted value in about
    95% of panels; intervals that treated every rating as independent would not."""
    rng = np.random.default_rng(2024)
    # the planted DMOS difference of A and B under the rounding and clipping of the scale: the mean
    # of a panel of 4000 viewers
    big = analysis.analyse(_simulate_mos(rng, viewers=4000, sentences=2), mode="mos", systems=["A", "B"])
    planted = big["differences"][0]["mean"]
    planted_a = big["mos"]["A"]["mean"]
    assert 0.5 < planted < 0.8
    hits = hits_a = naive_a = 0
    panels = 200
    for _ in range(panels):
        rows = _simulate_mos(rng)
        r = analysis.analyse(rows, mode="mos", systems=["A", "B"])
        d = r["differences"][0]
        hits += d["ci95"][0] <= planted <= d["ci95"][1]
        hits_a += r["mos"]["A"]["ci95"][0] <= planted_a <= r["mos"]["A"]["ci95"][1]
        # the naive interval of the MOS: every rating taken as independent
        a = [int(x["choice"]) for x in rows if x["chosen"] == "A"]
        naive_a += abs(np.mean(a) - planted_a) <= 1.96 * np.std(a, ddof=1) / np.sqrt(len(a))
    assert 0.90 * panels <= hits <= 0.99 * panels, hits
    assert 0.90 * panels <= hits_a <= 0.99 * panels, hits_a
    assert naive_a < hits_a - 0.08 * panels, (naive_a, hits_a)  # a viewer's ratings are not independent
    # keyword accuracy with viewers' skill: the cluster bootstrap
    p = {"audio": 0.3, "reference": 0.85, "A": 0.65, "B": 0.45}
    hits = {c: 0 for c in p}
    panels = 120
    for _ in range(panels):
        r = analysis.analyse(
            _simulate_intelligibility(rng, p=p),
            mode="intelligibility",
            systems=["A", "B"],
            conditions=list(p),
            snrs=[-6],
        )
        for c in p:
            lo, hi = r["accuracy"][c]["all"]["ci95"]
            hits[c] += lo <= p[c] <= hi
    assert all(0.87 * panels <= h <= panels for h in hits.values()), hits


def test_slow_clients_and_a_hundred_keepalive_browsers_do_not_lock_viewers_out(tmp_path):
    pkg = _package(tmp_path / "pkg", "ab", 3)
    d = definition.load(pkg)
    sha = d.sentences[0].videos["A"].sha256
    args = ["--request-timeout", "3", "--idle-timeout", "4", "--per-client", "32"]
    with Server(pkg, tmp_path / "v.sqlite", args, log=tmp_path / "server.log") as srv:
        until = time.monotonic() + 14
        spread, crowd = [], []
        slow = [
            threading.Thread(target=slow_client, args=(srv.url, f"127.0.2.{k}", 1.0, until, spread))
            for k in range(1, 151)
        ]  # 150 clients, one connection each
        slow += [
            threading.Thread(target=slow_client, args=(srv.url, "127.0.3.1", 1.0, until, crowd)) for _ in range(60)
        ]  # 60 connections from one address
        for t in slow:
            t.start()
        time.sleep(1.0)
        browsers = [KeepAliveBrowser(srv.url, f"/video/{sha}.mp4", source=f"127.0.4.{k}") for k in range(1, 101)]
        assert all(b.statuses == [200, 200] for b in browsers)
        assert sum(b.alive() for b in browsers) == 200  # 200 keep-alive connections held
        # a new viewer, with 150 + 32 slow connections and 200 idle ones open: served
        began = time.monotonic()
        v = HttpViewer(srv.url)
        v.start()
        t = v.next()["trial"]
        assert v.request(t["left"])[0] == 200
        print(f"a new viewer's start page, start and first trial: {time.monotonic() - began:.2f} s")
        why = browser_available()
        if not why:  # and a real browser's first page
            driver = chromium()
            try:
                driver.get(srv.url + "/")
                assert driver.find_elements("id", "start")
            finally:
                driver.quit()
        for t in slow:
            t.join(60)
        # the server closed every slow request after its 3 s (the clients would have gone on for 14 s)
        assert len(spread) == 150 and all(x is not None and x < 8 for x in spread), sorted(spread)[-5:]
        # from one address: at most 32 held at once, the others closed on accept
        held = [x for x in crowd if x is not None and x > 1.5]
        assert len(crowd) == 60 and len(held) <= 32, sorted(x or 0 for x in crowd)
        # idle keep-alive connections are closed after the idle timeout
        deadline = time.monotonic() + 15
        while sum(b.alive() for b in browsers) and time.monotonic() < deadline:
            time.sleep(0.5)
        assert sum(b.alive() for b in browsers) == 0
        for b in browsers:
            b.close()
    log = (tmp_path / "server.log").read_text()
    assert "whose request took over 3 s to arrive" in log and "refused connections from 127.0.3.1" in log
    assert "Traceback" not in log


LOCK = threading.Lock()


def _attacker(
    url: str, systems_of: dict, sizes: dict, n: int, record: dict, wait_events: bool, seed: int, source="127.0.9.9"
) -> None:
    """The replayed attack: viewers from one address voting for B, 7-169 ms after each pair is
    shown (or, with ``wait_events``, after faking a play-through), the attention check answered by
    file size (the larger file taken for the real recording)."""
    rng = random.Random(seed)

    def count(key, k=1):
        with LOCK:
            record[key] = record.get(key, 0) + k

    for _ in range(n):
        v = HttpViewer(url, source=source)
        try:
            v.start()
        except RuntimeError as e:
            count("refused", int("429" in str(e)))
            continue
        count("admitted")
        while (t := v.next()["trial"]) is not None:
            left, right = (systems_of[t[s].rsplit("/", 1)[1][:64]] for s in ("left", "right"))
            if wait_events:
                v.watch(t)
            time.sleep(rng.uniform(0.007, 0.169))
            if "reference" in (left, right):
                bigger = sizes[t["left"]] >= sizes[t["right"]]
                choice = "left" if bigger else "right"
            else:
                choice = "left" if left == "B" else "right"
            status, _ = v.vote(t["position"], choice)
            count(status)
            if status != 200:
                break


def test_a_replayed_ballot_stuffing_attack_is_refused_or_flagged_and_the_conclusion_holds(tmp_path):
    pkg = _package(tmp_path / "pkg", "ab", 6, seconds=0.24)
    d = definition.load(pkg)
    systems_of = systems_by_hash(d)
    sizes = {f"/video/{v.sha256}.mp4": v.path.stat().st_size for s in d.sentences for v in s.videos.values()}
    db = tmp_path / "votes.sqlite"
    base = ["--pairs", "4", "--attention", "1", "--threads", "16"]
    with Server(pkg, db, base, log=tmp_path / "server.log") as srv:
        errors = []

        def honest(k: int) -> None:
            try:
                http_panel_viewer(
                    srv.url, systems_of, Preference("A", 0.8), seed=k, source=f"127.0.5.{k}", think=(0.3, 0.5)
                )
            except Exception as e:  # noqa: BLE001 - reported below
                errors.append(repr(e))

        _run([threading.Thread(target=honest, args=(k,)) for k in range(1, 21)])
        assert not errors, errors[:3]
        # the attack as first tried, against the default limits: ten viewers from its address, then
        # 429s; every vote it casts without a play-through refused
        record = {"admitted": 0, "refused": 0}
        _attacker(srv.url, systems_of, sizes, 100, record, wait_events=False, seed=1)
        assert record["admitted"] == 10 and record["refused"] == 90 and record.get(409) == 10, record
        assert 200 not in record
    honest_only = analysis.analyse(_rows(db, d), d.pairs, mode="ab")
    # a stronger attacker: the limits lifted (or a hundred addresses), play-throughs faked at the
    # pace of the videos; 100 viewers
    loose = [*base, "--client-viewers", "0", "--viewers-per-minute", "0", "--per-client", "200"]
    with Server(pkg, db, loose, log=tmp_path / "server.log") as srv:
        record = {"admitted": 0, "refused": 0}
        threads = [
            threading.Thread(target=_attacker, args=(srv.url, systems_of, sizes, 1, record, True, k))
            for k in range(100)
        ]
        _run(threads)
        assert record["admitted"] == 100 and record.get(200) == 500, record
        # and one such viewer alone, from an address of its own (no burst, no load)
        _attacker(srv.url, systems_of, sizes, 1, {"admitted": 0, "refused": 0}, True, 99, source="127.0.9.10")
    r = analysis.analyse(_rows(db, d), d.pairs, mode="ab")
    every = r["all_viewers"]["pairs"][0]["pooled"]
    assert every["share"] < 0.5  # counted as cast, the attack flips the result to B...
    q = r["quality"]
    attackers = {str(v) for v in range(31, 131)}  # viewers 21-30: the first attack's, no votes
    assert attackers <= set(q["per_viewer"])
    assert all("burst" in q["per_viewer"][v] for v in attackers)  # 100 viewers from one client
    # the lone one answered each pair 7-169 ms after its play-through: too fast (under the load of a
    # hundred at once the server's own queue adds to the decision times it sees)
    assert "too-fast" in q["per_viewer"]["131"] and "burst" not in q["per_viewer"]["131"]
    assert not set(q["per_viewer"]) & {str(v) for v in range(1, 21)}  # no honest viewer flagged
    # ...the size of a file no longer gives the attention check away: about half failed it
    assert 25 <= len([v for v in r["attention"]["viewers_failed"] if v in attackers]) <= 75
    # without the flagged viewers the conclusion is the honest panel's
    screened = r["pairs"][0]
    assert screened == honest_only["pairs"][0]
    assert screened["pooled"]["share"] > 0.6 and screened["pooled"]["p"] < 0.01
    assert screened["viewers"]["A"] > screened["viewers"]["B"]
    md = analysis.markdown(r, "t")
    assert "101 of 121 viewers flagged" in md and "Every viewer, flagged ones included" in md


def _rows(db: Path, d) -> list[dict]:
    from vsynth.abtest.store import Store

    return Store(db, d).rows()


def _one_viewer(v: HttpViewer, answer, seed: int) -> None:
    """An HTTP viewer (started) of a MOS or intelligibility test: each trial played through, a
    human pause, then ``answer(trial, rng)`` (the vote's fields)."""
    rng = random.Random(seed)
    while (t := v.next()["trial"]) is not None:
        v.watch(t)
        time.sleep(rng.uniform(0.32, 0.45))
        status, out = v.vote(t["position"], **answer(t, rng))
        if status != 200:
            raise RuntimeError(f"{v.source}: vote on {t['position']}: {status} {out}")


def test_simulated_panels_of_the_mos_and_intelligibility_modes_recover_their_planted_effects(tmp_path):
    # MOS: ratings from planted qualities, each viewer with a bias
    pkg = _package(tmp_path / "mos", "mos", 3, seconds=0.24)
    d = definition.load(pkg)
    assert d.mode == "mos" and d.reference == "reference"
    systems_of = systems_by_hash(d)
    true = {"reference": 4.3, "A": 3.7, "B": 2.3}
    bias = {k: random.Random(k).gauss(0, 0.3) for k in range(1, 13)}
    errors = []

    def mos_viewer(k: int, v: HttpViewer) -> None:
        def answer(t, rng):
            s = systems_of[t["left"].rsplit("/", 1)[1][:64]]
            return {"rating": int(np.clip(round(true[s] + bias[k] + rng.gauss(0, 0.5)), 1, 5))}

        try:
            _one_viewer(v, answer, seed=k)
        except Exception as e:  # noqa: BLE001
            errors.append(repr(e))

    with Server(pkg, tmp_path / "mos.sqlite", ["--pairs", "2"], log=tmp_path / "mos.log") as srv:
        # a bad rating is refused
        v = HttpViewer(srv.url)
        v.start()
        t = v.next()["trial"]
        v.watch(t)
        assert v.vote(t["position"], rating=6)[0] == 400 and v.vote(t["position"], rating="5")[0] == 400
        viewers = [HttpViewer(srv.url, source=f"127.0.6.{k}") for k in range(1, 13)]
        for x in viewers:  # started in turn: viewer k is the test's viewer k + 1, its draw fixed
            x.start()
        _run([threading.Thread(target=mos_viewer, args=(k, x)) for k, x in enumerate(viewers, 1)])
        assert not errors, errors[:3]
        status, page = v.request("/results")
        assert status == 200 and b"DMOS" in page and b'id="plot"' in page
    r = analysis.analyse(_rows(tmp_path / "mos.sqlite", d), mode="mos", systems=d.systems)
    assert r["quality"]["flagged"] == 0
    diff = r["differences"][0]
    assert diff["ci95"][0] > 0.5 and diff["ci95"][0] < 1.4 < diff["ci95"][1]  # planted: 3.7 - 2.3 (before rounding)
    assert r["mos"]["reference"]["mean"] > r["mos"]["A"]["mean"] > r["mos"]["B"]["mean"]

    # intelligibility: keyword accuracy planted per condition
    pkg = _package(tmp_path / "intel", "intelligibility", 6, ["--snrs=-6,-3"], seconds=0.24)
    d = definition.load(pkg)
    assert d.conditions == ["A", "B", "reference", "audio"] and d.snrs == [-6.0, -3.0]
    assert all(s.keywords for s in d.sentences)
    stimulus_of = systems_by_hash(d)
    p = {"audio": 0.25, "reference": 0.9, "A": 0.7, "B": 0.45}
    keywords = {s.utt: s.keywords for s in d.sentences}
    utt_of = {v.sha256: s.utt for s in d.sentences for v in s.videos.values()}

    def intel_viewer(k: int, v: HttpViewer) -> None:
        def answer(t, rng):
            sha = t["left"].rsplit("/", 1)[1][:64]
            cond = stimulus_of[sha].split("@")[0]
            kw = keywords[utt_of[sha]]
            q = 1.0 if stimulus_of[sha].endswith("@clean") else p[cond]
            letter = kw["letter"] if rng.random() < q else "x" if kw["letter"] != "x" else "y"
            digit = kw["digit"] if rng.random() < q else str((int(kw["digit"]) + 1) % 10)
            return {"letter": letter, "digit": digit}

        try:
            _one_viewer(v, answer, seed=100 + k)
        except Exception as e:  # noqa: BLE001
            errors.append(repr(e))

    with Server(pkg, tmp_path / "intel.sqlite", ["--pairs", "6", "--attention", "1"], log=tmp_path / "i.log") as srv:
        v = HttpViewer(srv.url)
        v.start()
        t = v.next()["trial"]
        v.watch(t)
        assert v.vote(t["position"], letter="w", digit="1")[0] == 400  # not one of GRID's letters
        assert v.vote(t["position"], letter="a", digit="10")[0] == 400
        viewers = [HttpViewer(srv.url, source=f"127.0.7.{k}") for k in range(1, 25)]
        for x in viewers:
            x.start()
        _run([threading.Thread(target=intel_viewer, args=(k, x)) for k, x in enumerate(viewers, 1)])
        assert not errors, errors[:3]
    rows = _rows(tmp_path / "intel.sqlite", d)
    assert all(r["correct"] is not None for r in rows)
    r = analysis.analyse(rows, mode="intelligibility", systems=d.systems, conditions=d.conditions, snrs=d.snrs)
    assert r["attention"]["checks"] == r["attention"]["passed"] == 24
    for c, planted in p.items():
        lo, hi = r["accuracy"][c]["all"]["ci95"]
        assert lo <= planted <= hi, (c, planted, lo, hi)
    kept = r["benefit"]["A"]["all"]
    planted_kept = (p["A"] - p["audio"]) / (p["reference"] - p["audio"])
    assert kept["ci95"][0] <= planted_kept <= kept["ci95"][1] and r["benefit"]["B"]["all"]["kept"] < kept["kept"]
    md = analysis.markdown(r, "Lip reading in noise")
    assert "| A | " in md and "real face's benefit" in md


def test_each_mode_through_the_real_page_in_headless_chromium(tmp_path):
    why = browser_available()
    if why:
        pytest.skip(why)
    from test_abtest import ab_through_chromium

    shots = tmp_path / "shots"
    driver = chromium()
    try:
        ab_through_chromium(driver, _package(tmp_path / "ab", "ab", 4), tmp_path / "ab_run")
        driver.set_window_size(390, 844)  # a phone's width: nothing scrolls sideways
        for mode, extra, serve in (
            ("mos", [], ["--pairs", "1"]),
            ("intelligibility", ["--snrs=-6"], ["--pairs", "1", "--attention", "1"]),
        ):
            pkg = _package(tmp_path / mode, mode, 3, extra, seconds=0.24)
            d = definition.load(pkg)
            (shots / mode).mkdir(parents=True)
            with Server(pkg, tmp_path / f"{mode}.sqlite", serve, log=tmp_path / f"{mode}.log") as srv:
                n = browser_viewer(
                    driver,
                    srv.url,
                    systems_by_hash(d),
                    Preference("A", 1.0),
                    seed=1,
                    screenshots=shots / mode,
                    keywords={s.utt: s.keywords for s in d.sentences if s.keywords},
                )
                assert driver.find_element("id", "done").is_displayed()
                assert driver.execute_script("return document.documentElement.scrollWidth <= window.innerWidth")
            rows = _rows(tmp_path / f"{mode}.sqlite", d)
            assert len(rows) == n == (3 if mode == "mos" else 2)
            assert all(r["played_through_at"] for r in rows)  # the page reported every play-through
            if mode == "mos":
                assert {r["chosen"]: r["choice"] for r in rows}["A"] == "5"
            else:
                assert all(r["correct"] == 2 for r in rows)  # the right letter and digit, picked on the page
        for name in ("mos/start.png", "mos/pair.png", "intelligibility/pair.png", "intelligibility/digit.png"):
            assert (shots / name).stat().st_size > 3000
    finally:
        driver.quit()

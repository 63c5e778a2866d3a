"""The Cohen–Massaro dominance model of stages 8-9 and its emcee fit (src/vsynth/dominance/)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vsynth.data.ctm import Segment
from vsynth.dominance import fit as fitmod
from vsynth.dominance.fit import (
    Posterior,
    diagnostics,
    final_targets,
    find_map,
    initial_point,
    laplace_covariance,
    parameter_names,
    problem_of,
    sample,
)
from vsynth.dominance.model import (
    DominanceError,
    Utterance,
    design,
    load_dominance_config,
    log_marginal,
    make_pairs,
    normal_equations,
    normal_equations_of,
    solve_targets,
    unpack,
)
from vsynth.phones import PHONES

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests/data/dominance_tiny.yaml"


def _config(**changes):
    """The tiny config, at the rate stage 8's training takes from the data (100 fps here)."""
    return dataclasses.replace(load_dominance_config(TINY), **{"frame_rate": 100.0, **changes})


def _classes(config):
    names = list(config.classes)
    return names, {p: names.index(g) for g, ms in config.classes.items() for p in ms}


def _utterances(count: int, rng, phones=None, length: int = 10) -> list[Utterance]:
    phones = phones or list(PHONES[2:])
    out = []
    for i in range(count):
        segs, t = [Segment(0.0, 0.25, "sil")], 0.25
        for _ in range(length):
            d = float(rng.uniform(0.06, 0.2))
            segs.append(Segment(t, t + d, phones[int(rng.integers(len(phones)))]))
            t += d
        segs.append(Segment(t, t + 0.25, "sil"))
        out.append(Utterance(f"u{i:03d}", segs))
    return out


def _noise(utts, dim: int, rng) -> list[Utterance]:
    """Random AAM frames for each utterance, as many as its phones last."""
    for u in utts:
        u.feats = rng.normal(size=(int(round(u.phones[-1].end * 100)), dim))
    return utts


def _plant(utts, config, params, targets, noise, rng):
    """Give each utterance the model's own trajectory for ``params`` and ``targets``, plus noise."""
    names, class_of = _classes(config)
    index = {p: i for i, p in enumerate(PHONES)}
    for u in utts:
        n = int(round(u.phones[-1].end * config.frame_rate))
        pairs = make_pairs([u], config.frame_rate, config.window, index, class_of, 1, {u.utt: n})
        clean = np.asarray(design(pairs, params, len(PHONES)) @ targets)
        u.feats = clean + noise * rng.standard_normal(clean.shape)


def test_the_posterior_covers_the_planted_dominance_parameters(tmp_path):
    """On data made by the model itself, every planted parameter lies inside the posterior's 99% interval,
    and the median is close to it."""
    rng = np.random.default_rng(3)
    config = _config(fit_utterances=40, walkers=24, steps=300, burn=100, fit_coefficients=3)
    names, _ = _classes(config)
    truth = initial_point(config, len(names)) + rng.normal(0, 0.3, 4 * len(names) - 1)
    truth[3 * len(names) - 1 :] = [1.3, 0.9, 1.1]
    utts = _utterances(40, rng)
    _plant(utts, config, unpack(truth, len(names)), rng.normal(0, 1, (len(PHONES), 3)), 0.05, rng)
    model, report = fitmod.fit(utts, config, tmp_path, progress=False, log=lambda m: None)
    chain = np.load(tmp_path / "posterior.npz")["chain"][config.burn :].reshape(-1, len(truth))
    lo, hi = np.percentile(chain, [0.5, 99.5], axis=0)
    outside = [(n, t, a, b) for n, t, a, b in zip(parameter_names(names), truth, lo, hi) if not a <= t <= b]
    assert not outside, outside
    assert np.abs(np.median(chain, axis=0) - truth).max() < 0.1
    d = report["diagnostics"]
    assert 0.1 < d["acceptance_mean"] < 0.7 and d["tau_max"] > 0 and d["effective_samples_min"] > 100
    assert report["laplace_start"] == "full"
    for g in names:  # the report's intervals are of the natural parameters
        assert set(report["posterior"][g]) == {"phones", "alpha", "theta_before", "theta_after", "c"}


def test_closed_form_targets_equal_a_brute_force_least_squares_fit():
    rng = np.random.default_rng(0)
    config = _config()
    names, class_of = _classes(config)
    utts = _noise(_utterances(6, rng), 4, rng)
    problem = problem_of(utts, config, None, 1)
    params = unpack(initial_point(config, len(names)) + rng.normal(0, 0.3, 4 * len(names) - 1), len(names))
    a = design(problem.pairs, params, len(PHONES))
    dense = a.toarray()
    assert np.allclose(dense.sum(1), 1.0)  # the dominances of each frame are normalised
    ata, aty = normal_equations(a, problem.y)
    fast = normal_equations_of(problem.pairs, params, problem.y, len(PHONES))
    assert np.allclose(fast[0], ata) and np.allclose(fast[1], aty)
    targets, seen = solve_targets(ata, aty, 0.0)
    brute = np.linalg.lstsq(dense[:, seen], problem.y, rcond=None)[0]
    assert np.allclose(targets[seen], brute, atol=1e-8)
    assert np.isnan(targets[~seen]).all() and seen.sum() < len(PHONES)
    # The marginal likelihood against its formula on the dense matrices.
    x = dense[:, seen]
    rss = ((problem.y - x @ brute) ** 2).sum(0)
    n, k, p = problem.y.shape[0], problem.y.shape[1], x.shape[1]
    want = -0.5 * k * np.linalg.slogdet(x.T @ x)[1] - 0.5 * (n - p) * np.log(rss).sum()
    assert log_marginal(problem.pairs, params, problem.y, len(PHONES), 0.0) == pytest.approx(want, rel=1e-9)


def test_a_phone_without_training_data_falls_back_to_its_class_and_says_so():
    rng = np.random.default_rng(1)
    config = _config()
    names, _ = _classes(config)
    utts = _noise(_utterances(5, rng, phones=["p", "b", "aa", "t"]), 2, rng)  # no m: bilabial has p and b
    model, notes, _ = final_targets(utts, config, unpack(initial_point(config, len(names)), len(names)))
    m, p, b = (PHONES.index(x) for x in ("m", "p", "b"))
    assert np.allclose(model.targets[m], model.targets[[p, b]].mean(0))
    assert "'m' has no training data" in notes["m"] and "bilabial" in notes["m"]
    assert not np.isnan(model.targets).any()  # every phone can be synthesised
    y = model.synthesise([Segment(0, 0.1, "sil"), Segment(0.1, 0.2, "m"), Segment(0.2, 0.3, "sil")], 30, "x")
    assert y.shape == (30, 2) and np.isfinite(y).all()
    with pytest.raises(DominanceError, match="utterance x: phone 'qq'"):
        model.synthesise([Segment(0, 0.1, "qq")], 10, "x")


def test_a_non_finite_likelihood_stops_with_the_offending_parameters():
    rng = np.random.default_rng(2)
    config = _config()
    names, _ = _classes(config)
    utts = _noise(_utterances(3, rng), 2, rng)
    problem = problem_of(utts, config, None, 4)
    problem.y[3, 1] = np.nan  # what no loaded archive can hold (its reader refuses NaN): the guard itself
    theta = initial_point(config, len(names))
    named = r"non-finite likelihood \(nan\) at .*log_alpha\[bilabial\]=0, .*c\[other\]=1"
    with pytest.raises(DominanceError, match=named):
        Posterior(problem, config)(theta)
    assert Posterior(problem, config)(np.r_[theta[:-1], 5.0]) == -np.inf  # outside the prior: rejected, no error


def test_a_killed_chain_resumes_to_the_uninterrupted_one(tmp_path, monkeypatch):
    rng = np.random.default_rng(4)
    config = _config(walkers=24, steps=30, burn=10, fit_stride=4)
    names, _ = _classes(config)
    utts = _utterances(6, rng)
    _plant(utts, config, unpack(initial_point(config, len(names)), len(names)),
           rng.normal(size=(len(PHONES), 2)), 0.1, rng)
    posterior = Posterior(problem_of(utts, config, 2, 4), config)
    start, _ = find_map(posterior, initial_point(config, len(names)), max_evaluations=300)
    cov = laplace_covariance(posterior, start)
    monkeypatch.setattr(fitmod, "CHUNK", 10)
    whole = sample(posterior, start, config, None, False, "k", covariance=cov)

    class Killed(Exception):
        pass

    def kill(done):
        if done == 20:
            raise Killed

    with pytest.raises(Killed):
        sample(posterior, start, config, tmp_path / "chain.npz", False, "k", on_chunk=kill, covariance=cov)
    resumed = sample(posterior, start, config, tmp_path / "chain.npz", False, "k", covariance=cov)
    assert np.array_equal(resumed["chain"], whole["chain"])
    assert np.array_equal(resumed["acceptance"], whole["acceptance"])
    other = sample(posterior, start, config, tmp_path / "chain.npz", False, "another key", covariance=cov)
    assert np.array_equal(other["chain"], whole["chain"])  # a checkpoint of another fit is not reused
    d = diagnostics(whole["chain"], whole["acceptance"], config.burn)
    assert len(d["tau"]) == len(start) and not d["reliable"]  # 20 kept steps are far from 50 tau


def test_the_config_must_partition_the_phones(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"base: {TINY}\nclasses:\n  silence: [sil, sp]\n  lips: [p, b, m, p]\n")
    with pytest.raises(DominanceError, match="phone 'p' is in classes lips and lips|phone\\(s\\) in no class"):
        load_dominance_config(bad)
    bad.write_text(f"base: {TINY}\nwalkers: 10\n")
    with pytest.raises(DominanceError, match="at least twice as many walkers"):
        load_dominance_config(bad)
    shipped = load_dominance_config(ROOT / "conf/dominance.yaml")
    assert list(shipped.classes)[0] == "silence" and shipped.walkers >= 2 * (4 * len(shipped.classes) - 1)


def test_the_tool_names_a_training_utterance_whose_phones_do_not_fit_its_frames(tmp_path):
    """dominance train skips and names it; with too few left it stops, naming the data dir."""
    from vsynth.utils.kaldi_io import write_ark

    rng = np.random.default_rng(5)
    utts = _utterances(4, rng)
    data = tmp_path / "data"
    data.mkdir()
    lines = [f"{u.utt} 1 {s.start:.2f} {s.end - s.start:.2f} {s.symbol}" for u in utts for s in u.phones]
    (data / "phones.ctm").write_text("\n".join(lines) + "\n")
    items = [(u.utt, rng.normal(size=(int(round(u.phones[-1].end * 100)) + (40 if i == 2 else 0), 30)))
             for i, u in enumerate(utts)]
    write_ark(data / "feats", items)
    (data / "frame_rate").write_text("100\n")
    proc = subprocess.run([sys.executable, "-m", "vsynth.bin.dominance", "train", "--no-progress", "--config",
                           str(TINY), str(data), str(tmp_path / "exp")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1
    assert f"skipped: {utts[2].utt}: its phones end at frame" in proc.stderr
    assert "only 3 of 4 utterances usable (need 95%)" in proc.stderr
    assert not (tmp_path / "exp/model.npz").exists()


def test_the_dominance_row_sits_in_the_table_5_block(tmp_path):
    from vsynth.scoring.report import write_results

    s = {k: {"mean": 0.5, "std": 0.1} for k in ("correlation", "rmse", "rmse_centred")}
    s["gv_ratio"] = {"mean": 0.4, "std": 0.1}
    write_results({"D": s, "HSMM": s, "Dominance": s}, tmp_path / "R.md", 3)
    text = (tmp_path / "R.md").read_text()
    block = text.split("## Speech units")[1].split("\n## ")[0]
    assert "| Dominance | - | - | 0.500 (0.100) |" in block and "Cohen & Massaro (1993)" in block
    assert "## Other systems" not in text
    json.dumps(s)

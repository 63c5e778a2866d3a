"""Fitting the dominance model (:mod:`vsynth.dominance.model`): emcee samples the dominance
parameters of the phone classes from their marginal posterior (targets integrated out in closed
form), started from the MAP estimate; the posterior median then fixes the dominances and the targets
of every phone are solved on the whole training set.

Priors (weak, on the sampler's coordinates): log alpha ~ N(0, log_alpha_sd) for every class but the
first (whose alpha is 1); log theta_before, log theta_after ~ N(log_theta_mean, log_theta_sd); c ~
U(c_min, c_max). The likelihood is evaluated on ``fit_utterances`` training utterances chosen by the
seed, every ``fit_stride``-th frame (4 at 100 fps = the 25 fps of GRID's video: the 100 fps stream
is interpolated from it, so nearer frames are not independent measurements), over the first
``fit_coefficients`` AAM coefficients. The chain is checkpointed every ``CHUNK`` steps with the
sampler's random state, so a killed fit resumes and ends as the uninterrupted one would.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vsynth.data.ctm import read_ctm
from vsynth.dominance.model import (
    PARAMS,
    DominanceConfig,
    DominanceError,
    Pairs,
    Utterance,
    class_fallback,
    design,
    log_marginal,
    make_pairs,
    normal_equations,
    solve_targets,
    unpack,
)
from vsynth.phones import PHONES
from vsynth.utils.fileio import atomic_path
from vsynth.utils.kaldi_io import iter_scp

CHUNK = 200  # steps between checkpoints


@dataclass
class Problem:
    """What the posterior needs: the pairs, the frames to fit, the phone and class indices."""

    pairs: Pairs
    y: np.ndarray
    phones: list[str]
    classes: list[str]
    class_of: dict[str, int]  # phone -> index in classes
    ridge: float

    @property
    def num_classes(self) -> int:
        return len(self.classes)


def parameter_names(classes: list[str]) -> list[str]:
    """The sampler's coordinates, by name."""
    return (
        [f"log_alpha[{g}]" for g in classes[1:]]
        + [f"log_theta_before[{g}]" for g in classes]
        + [f"log_theta_after[{g}]" for g in classes]
        + [f"c[{g}]" for g in classes]
    )


class Posterior:
    """log posterior of the sampler's coordinates (picklable, for a process pool)."""

    def __init__(self, problem: Problem, config: DominanceConfig):
        self.problem = problem
        self.config = config

    def log_prior(self, theta: np.ndarray) -> float:
        c = self.config
        g = self.problem.num_classes
        shapes = theta[3 * g - 1 :]
        if np.any(shapes <= c.c_min) or np.any(shapes >= c.c_max):
            return -np.inf
        la = theta[: g - 1]
        lt = theta[g - 1 : 3 * g - 1]
        return float(
            -0.5 * np.sum((la / c.log_alpha_sd) ** 2) - 0.5 * np.sum(((lt - c.log_theta_mean) / c.log_theta_sd) ** 2)
        )

    def __call__(self, theta: np.ndarray) -> float:
        theta = np.asarray(theta, float)
        lp = self.log_prior(theta)
        if not np.isfinite(lp):
            return -np.inf
        p = self.problem
        with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
            ll = log_marginal(p.pairs, unpack(theta, p.num_classes), p.y, len(p.phones), p.ridge)
        if not np.isfinite(ll):
            named = ", ".join(f"{n}={v:.4g}" for n, v in zip(parameter_names(p.classes), theta))
            raise DominanceError(f"non-finite likelihood ({ll}) at the dominance parameters {named}")
        return lp + ll


def load_training(phones_ctm, feats_scp, rate: float, tolerance: int = 5) -> tuple[list[Utterance], list[str]]:
    """The utterances with both phones and AAM frames, cut to the phones' extent; the others, and those
    whose phones and frames disagree by more than ``tolerance`` frames, named in the second list."""

    phones = read_ctm(phones_ctm)
    utts, bad = [], []
    for utt, feats in iter_scp(feats_scp):
        segs = phones.get(utt)
        if not segs:
            bad.append(f"{utt}: no phones in {phones_ctm}")
            continue
        n = int(round(segs[-1].end * rate))
        if abs(n - len(feats)) > tolerance:
            bad.append(f"{utt}: its phones end at frame {n}, its AAM stream has {len(feats)} frames ({feats_scp})")
            continue
        utts.append(Utterance(utt, segs, np.asarray(feats[:n], float)))
    for utt in sorted(set(phones) - {u.utt for u in utts} - {b.split(":")[0] for b in bad}):
        bad.append(f"{utt}: no AAM frames in {feats_scp}")
    return utts, bad


def problem_of(utts: list[Utterance], config: DominanceConfig, coefficients: int | None, stride: int) -> Problem:
    phones = list(PHONES)
    classes = list(config.classes)
    class_of = {p: classes.index(g) for g, members in config.classes.items() for p in members}
    index = {p: i for i, p in enumerate(phones)}
    pairs = make_pairs(utts, config.frame_rate, config.window, index, class_of, stride)
    y = np.concatenate([u.feats[::stride, :coefficients] for u in utts])
    if len(y) != pairs.num_frames:
        raise DominanceError(f"internal: {len(y)} frames for {pairs.num_frames} rows of the design")
    return Problem(pairs, y, phones, classes, class_of, config.ridge)


def initial_point(config: DominanceConfig, num_classes: int) -> np.ndarray:
    """The prior's centre: alpha 1, theta exp(log_theta_mean), c midway (1 where it is in range)."""
    c = 1.0 if config.c_min < 1.0 < config.c_max else 0.5 * (config.c_min + config.c_max)
    g = num_classes
    return np.concatenate([np.zeros(g - 1), np.full(2 * g, config.log_theta_mean), np.full(g, c)])


def find_map(posterior: Posterior, start: np.ndarray, max_evaluations: int = 4000) -> tuple[np.ndarray, float]:
    """The MAP estimate by L-BFGS-B (numerical gradients), c held inside its prior's open interval."""
    from scipy.optimize import minimize

    c = posterior.config
    g = posterior.problem.num_classes
    eps = 1e-3 * (c.c_max - c.c_min)
    bounds = [(None, None)] * (3 * g - 1) + [(c.c_min + eps, c.c_max - eps)] * g
    res = minimize(lambda x: -posterior(x), start, method="L-BFGS-B", bounds=bounds,
                   options={"maxfun": max_evaluations})
    return res.x, float(-res.fun)


def laplace_covariance(posterior: Posterior, x: np.ndarray, step: float = 1e-3) -> np.ndarray | None:
    """The inverse of the negative Hessian of the log posterior at ``x`` (central differences), the
    Laplace approximation's covariance. Where it is not positive definite (a MAP on a prior's bound, a
    flat direction), the diagonal alone, each variance the inverse curvature of its coordinate (at
    most 0.1^2, and 0.01^2 where the curvature is not negative); None where nothing is finite."""
    d = len(x)
    f0 = posterior(x)
    h = np.zeros((d, d))
    e = np.eye(d) * step
    for i in range(d):
        for j in range(i, d):
            if i == j:
                v = (posterior(x + e[i]) - 2 * f0 + posterior(x - e[i])) / step**2
            else:
                v = (posterior(x + e[i] + e[j]) - posterior(x + e[i] - e[j]) - posterior(x - e[i] + e[j])
                     + posterior(x - e[i] - e[j])) / (4 * step**2)
            h[i, j] = h[j, i] = v
    if not np.all(np.isfinite(h)):
        return None
    try:
        cov = np.linalg.inv(-h)
        np.linalg.cholesky(cov)
        return cov
    except np.linalg.LinAlgError:
        curvature = -np.diag(h)
        var = np.where(curvature > 0, 1.0 / np.maximum(curvature, 1e-300), 1e-4)
        return np.diag(np.minimum(var, 1e-2))


def _config_key(config: DominanceConfig, utts: list[str]) -> str:
    payload = json.dumps([asdict(config), utts], sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def sample(posterior: Posterior, start: np.ndarray, config: DominanceConfig, checkpoint: Path | None = None,
           progress: bool = True, key: str = "", on_chunk=None, covariance: np.ndarray | None = None) -> dict:
    """emcee's affine-invariant ensemble (the stretch move) started from draws of N(start,
    covariance) (the Laplace approximation at the MAP; a small ball where there is none),
    ``config.steps`` steps in chunks of CHUNK, resumed from ``checkpoint`` when it holds the same
    ``key``. Returns chain (steps, walkers, dim), log_prob (steps, walkers), acceptance fraction per
    walker and the CPU seconds spent sampling."""
    import emcee

    dim = len(start)
    rng = np.random.RandomState(config.seed)
    if covariance is not None:
        coords = start + rng.standard_normal((config.walkers, dim)) @ np.linalg.cholesky(covariance).T
    else:
        coords = start + 1e-3 * rng.standard_normal((config.walkers, dim))
    g = posterior.problem.num_classes
    coords[:, 3 * g - 1 :] = np.clip(coords[:, 3 * g - 1 :], config.c_min + 1e-6, config.c_max - 1e-6)
    state = emcee.State(coords, random_state=rng.get_state())
    chains, log_probs, accepted, seconds = [], [], np.zeros(config.walkers), 0.0
    if checkpoint is not None and checkpoint.is_file():
        with np.load(checkpoint, allow_pickle=False) as z:
            if str(z["key"]) == key:
                chains, log_probs = [z["chain"]], [z["log_prob"]]
                accepted, seconds = z["accepted"], float(z["seconds"])
                rs = ("MT19937", z["rs_keys"], int(z["rs_pos"]), int(z["rs_has_gauss"]), float(z["rs_cached"]))
                state = emcee.State(z["coords"], log_prob=z["last_log_prob"], random_state=rs)
    done = sum(len(c) for c in chains)
    while done < config.steps:
        n = min(CHUNK, config.steps - done)
        sampler = emcee.EnsembleSampler(config.walkers, dim, posterior)
        t0 = time.process_time()
        state = sampler.run_mcmc(state, n, progress=progress, progress_kwargs={"desc": f"emcee {done}-{done + n}"})
        seconds += time.process_time() - t0
        chains.append(sampler.get_chain())
        log_probs.append(sampler.get_log_prob())
        accepted = accepted + sampler.backend.accepted
        done += n
        if checkpoint is not None:
            rs = state.random_state
            with atomic_path(checkpoint) as tmp:
                with open(tmp, "wb") as f:
                    np.savez(
                        f, key=key, chain=np.concatenate(chains), log_prob=np.concatenate(log_probs),
                        accepted=accepted, seconds=seconds, coords=state.coords, last_log_prob=state.log_prob,
                        rs_keys=rs[1], rs_pos=rs[2], rs_has_gauss=rs[3], rs_cached=rs[4],
                    )
        if on_chunk is not None:
            on_chunk(done)
    chain = np.concatenate(chains)
    return {
        "chain": chain,
        "log_prob": np.concatenate(log_probs),
        "acceptance": accepted / len(chain),
        "cpu_seconds": seconds,
    }


def diagnostics(chain: np.ndarray, acceptance: np.ndarray, burn: int) -> dict:
    """Acceptance fraction, integrated autocorrelation times (emcee.autocorr, after the burn-in) and
    the effective number of samples (walkers x kept steps / tau, per coordinate)."""
    import emcee

    kept = chain[burn:]  # (steps, walkers, dim): emcee's autocorrelation wants the walkers apart
    tau = emcee.autocorr.integrated_time(kept, tol=0)
    n = kept.shape[0] * kept.shape[1]
    return {
        "acceptance_mean": float(np.mean(acceptance)),
        "acceptance_min": float(np.min(acceptance)),
        "acceptance_max": float(np.max(acceptance)),
        "tau": [float(t) for t in tau],
        "tau_max": float(np.max(tau)),
        "tau_mean": float(np.mean(tau)),
        "kept_steps": int(kept.shape[0]),
        "steps_over_tau": float(kept.shape[0] / np.max(tau)),
        "effective_samples": [float(n / t) for t in tau],
        "effective_samples_min": float(n / np.max(tau)),
        "reliable": bool(kept.shape[0] > 50 * np.max(tau)),  # emcee's own rule for trusting tau
    }


def kept_samples(chain: np.ndarray, burn: int) -> np.ndarray:
    """The chain's samples after the burn-in, every walker's, as (samples, dim)."""
    return chain[burn:].reshape(-1, chain.shape[-1])


def summarise(chain: np.ndarray, burn: int, classes: list[str], phones_of: dict[str, list[str]]) -> dict:
    """Per class: its phones and the posterior median and 5-95% interval of each natural parameter."""
    flat = kept_samples(chain, burn)
    natural = np.stack([unpack(x, len(classes)) for x in flat])  # (samples, classes, 4)
    out = {}
    for gi, g in enumerate(classes):
        row = {"phones": phones_of[g]}
        for pi, name in enumerate(PARAMS):
            q = np.percentile(natural[:, gi, pi], [5, 50, 95])
            row[name] = {"median": float(q[1]), "p05": float(q[0]), "p95": float(q[2])}
        out[g] = row
    return out


@dataclass
class DominanceModel:
    phones: list[str]
    classes: list[str]
    class_of: dict[str, int]
    params: np.ndarray  # (classes, 4): alpha, theta_before, theta_after, c
    targets: np.ndarray  # (phones, dim)
    frame_rate: float
    window: float

    def save(self, path) -> None:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, phones=np.array(self.phones), classes=np.array(self.classes),
                         class_of=np.array([self.class_of[p] for p in self.phones]), params=self.params,
                         targets=self.targets, frame_rate=self.frame_rate, window=self.window)

    @classmethod
    def load(cls, path) -> "DominanceModel":
        with np.load(path, allow_pickle=False) as z:
            phones = [str(p) for p in z["phones"]]
            return cls(phones, [str(c) for c in z["classes"]], dict(zip(phones, map(int, z["class_of"]))),
                       z["params"], z["targets"], float(z["frame_rate"]), float(z["window"]))

    def synthesise(self, phones, num_frames: int | None = None, utt: str = "utterance") -> np.ndarray:
        """The trajectory (frames x dim) of one utterance's phone segments."""
        u = Utterance(utt, list(phones))
        index = {p: i for i, p in enumerate(self.phones)}
        counts = {utt: num_frames} if num_frames is not None else None
        pairs = make_pairs([u], self.frame_rate, self.window, index, self.class_of, 1, counts)
        return np.asarray(design(pairs, self.params, len(self.phones)) @ self.targets)


def final_targets(
    utts: list[Utterance], config: DominanceConfig, params: np.ndarray
) -> tuple[DominanceModel, dict[str, str], float]:
    """Every phone's targets, all AAM coefficients, on every frame of ``utts`` for fixed dominances;
    phones never seen take their class's mean target (the notes say which). Also the model's RMSE on
    those frames over the first ``fit_coefficients`` coefficients (from the same design matrix)."""
    problem = problem_of(utts, config, None, 1)
    a = design(problem.pairs, params, len(problem.phones))
    ata, aty = normal_equations(a, problem.y)
    targets, seen = solve_targets(ata, aty, config.ridge)
    targets, notes = class_fallback(targets, seen, problem.phones, problem.class_of, problem.classes)
    k = config.fit_coefficients
    rmse = float(np.sqrt(np.mean((np.asarray(a @ targets[:, :k]) - problem.y[:, :k]) ** 2)))
    model = DominanceModel(problem.phones, problem.classes, problem.class_of, params, targets, config.frame_rate,
                           config.window)
    return model, notes, rmse


def fit(
    utts: list[Utterance], config: DominanceConfig, workdir: Path, progress: bool = True, log=print
) -> tuple[DominanceModel, dict]:
    """The whole fit: subsample, MAP, emcee, diagnostics, posterior median, final targets."""
    t_wall, t_cpu = time.time(), time.process_time()
    rng = np.random.default_rng(config.seed)
    names = sorted(u.utt for u in utts)
    chosen = sorted(rng.choice(len(names), size=min(config.fit_utterances, len(names)), replace=False))
    subset = {names[i] for i in chosen}
    fit_utts = [u for u in utts if u.utt in subset]
    problem = problem_of(fit_utts, config, config.fit_coefficients, config.fit_stride)
    posterior = Posterior(problem, config)
    counts = {p: 0 for p in problem.phones}
    for u in fit_utts:
        for seg in u.phones:
            counts[seg.symbol] += 1
    log(f"dominance: fitting on {len(fit_utts)} of {len(utts)} training utterances, every {config.fit_stride}th "
        f"frame ({problem.pairs.num_frames} frames, {len(problem.pairs.frame)} frame-phone pairs), "
        f"{problem.y.shape[1]} coefficients, {len(parameter_names(problem.classes))} dominance parameters")
    start = initial_point(config, problem.num_classes)
    t0 = time.process_time()
    x_map, lp_map = find_map(posterior, start)
    map_seconds = time.process_time() - t0
    log(f"dominance: MAP log posterior {lp_map:.1f} ({map_seconds:.1f} s)")
    t0 = time.process_time()
    covariance = laplace_covariance(posterior, x_map)
    laplace_seconds = time.process_time() - t0
    full = covariance is not None and np.count_nonzero(covariance - np.diag(np.diag(covariance))) > 0
    log("dominance: walkers start from the Laplace approximation at the MAP" if full else
        "dominance: walkers start from the MAP, spread by each coordinate's curvature (the Hessian there is not "
        "negative definite)" if covariance is not None else
        "dominance: WARNING: no finite curvature at the MAP: walkers start from a small ball")
    key = _config_key(config, sorted(subset))
    run = sample(posterior, x_map, config, workdir / "chain.npz", progress, key, covariance=covariance)
    diag = diagnostics(run["chain"], run["acceptance"], config.burn)
    log(f"dominance: acceptance {diag['acceptance_mean']:.3f}, tau max {diag['tau_max']:.1f} steps, "
        f"effective samples min {diag['effective_samples_min']:.0f}")
    phones_of = {g: list(ms) for g, ms in config.classes.items()}
    summary = summarise(run["chain"], config.burn, problem.classes, phones_of)
    median = np.median(kept_samples(run["chain"], config.burn), axis=0)
    params = unpack(median, problem.num_classes)
    model, notes, train_rmse = final_targets(utts, config, params)
    for n in notes.values():
        log(f"dominance: WARNING: {n}")
    report = {
        "utterances": len(utts),
        "fit_utterances": sorted(subset),
        "fit_frames": int(problem.pairs.num_frames),
        "fit_pairs": int(len(problem.pairs.frame)),
        "phone_occurrences_in_fit": counts,
        "parameters": parameter_names(problem.classes),
        "map": [float(v) for v in x_map],
        "map_log_posterior": lp_map,
        "map_cpu_seconds": map_seconds,
        "laplace_cpu_seconds": laplace_seconds,
        "laplace_start": "full" if full else "diagonal" if covariance is not None else "none",
        "sampling_cpu_seconds": run["cpu_seconds"],
        "wall_seconds": time.time() - t_wall,
        "cpu_seconds": time.process_time() - t_cpu,
        "walkers": config.walkers,
        "steps": config.steps,
        "burn": config.burn,
        "diagnostics": diag,
        "posterior": summary,
        "median": [float(v) for v in median],
        "fallbacks": notes,
        "train_rmse": train_rmse,
        "threads": os.environ.get("OMP_NUM_THREADS", ""),
    }
    names = np.array(report["parameters"])
    with atomic_path(workdir / "posterior.npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, chain=run["chain"], log_prob=run["log_prob"], names=names)
    return model, report


def posterior_samples(chain: np.ndarray, burn: int, num_classes: int, count: int, seed: int) -> np.ndarray:
    """``count`` natural-parameter draws (count, classes, 4) from the kept chain."""
    flat = kept_samples(chain, burn)
    idx = np.random.default_rng(seed).choice(len(flat), size=min(count, len(flat)), replace=False)
    return np.stack([unpack(flat[i], num_classes) for i in idx])



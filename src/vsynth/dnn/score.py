"""Stage 10: objective scores, as in Thangthai et al. (2016): per utterance, the correlation and RMSE between the
synthesised and the tracked reference AAM coefficients, averaged over the first five coefficients;
then mean and standard deviation over the test utterances. RMSE is in the units of the AAM vector
(combined-model coefficients). Also the global-variance ratio, synthesis over reference."""

from __future__ import annotations

import numpy as np


def utterance_scores(ref: np.ndarray, syn: np.ndarray, num_coefficients: int = 5) -> dict[str, float]:
    n = min(len(ref), len(syn))
    r, s = np.asarray(ref[:n, :num_coefficients], float), np.asarray(syn[:n, :num_coefficients], float)
    corr = [
        np.corrcoef(r[:, k], s[:, k])[0, 1] if r[:, k].std() > 0 and s[:, k].std() > 0 else 0.0
        for k in range(r.shape[1])
    ]
    rmse = np.sqrt(((r - s) ** 2).mean(0))
    gv = s.var(0) / np.maximum(r.var(0), 1e-12)
    return {"correlation": float(np.mean(corr)), "rmse": float(np.mean(rmse)), "gv_ratio": float(np.mean(gv))}


def system_scores(refs: dict[str, np.ndarray], syns: dict[str, np.ndarray], num_coefficients: int = 5) -> dict:
    missing = sorted(set(refs) - set(syns))
    if missing:
        raise ValueError(f"no synthesis for {len(missing)} reference utterance(s), e.g. {missing[0]}")
    per = {u: utterance_scores(refs[u], syns[u], num_coefficients) for u in sorted(refs)}
    out = {"utterances": len(per), "coefficients": num_coefficients, "per_utterance": per}
    for key in ("correlation", "rmse", "gv_ratio"):
        v = np.array([p[key] for p in per.values()])
        out[key] = {"mean": float(v.mean()), "std": float(v.std())}
    return out

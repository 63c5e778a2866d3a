"""Stage 12: objective scores, as in Thangthai et al. (2016): per utterance, the correlation and RMSE between the
synthesised and the tracked reference AAM coefficients, averaged over the first five coefficients;
then mean and standard deviation over the test utterances. RMSE is in the units of the AAM vector
(combined-model coefficients). Also the global-variance ratio, synthesis over reference, and two
scores that compare across models and speakers:

- ``rmse_centred``: the RMSE with each utterance's own mean removed from both streams, so a constant
  offset (the speaker's level that day, the model's bias) does not count;
- ``landmark_px`` / ``landmark_iod``: the mean distance of the 34 landmarks decoded from the
  synthesised AAM shape against those decoded from the reference (both at the speaker background's
  pose), in pixels and in % of the inter-ocular distance.
"""

from __future__ import annotations

import numpy as np


def landmarks(model, coefficients: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(T, 34, 2) image landmarks of the shape part of AAM vectors (T, d) at one pose; a stream of
    fewer coefficients than the model's has the rest at zero."""
    given = np.asarray(coefficients, float)[:, : model.dim]
    c = np.zeros((len(given), model.dim))
    c[:, : given.shape[1]] = given
    return model.shape_from_params(model.decode(c)[0], np.asarray(pose, float))


def utterance_scores(
    ref: np.ndarray, syn: np.ndarray, num_coefficients: int = 5, shape_model=None, iod: float | None = None
) -> dict[str, float]:
    n = min(len(ref), len(syn))
    r, s = np.asarray(ref[:n, :num_coefficients], float), np.asarray(syn[:n, :num_coefficients], float)
    corr = [
        np.corrcoef(r[:, k], s[:, k])[0, 1] if r[:, k].std() > 0 and s[:, k].std() > 0 else 0.0
        for k in range(r.shape[1])
    ]
    rmse = np.sqrt(((r - s) ** 2).mean(0))
    centred = np.sqrt((((r - r.mean(0)) - (s - s.mean(0))) ** 2).mean(0))
    gv = s.var(0) / np.maximum(r.var(0), 1e-12)
    out = {
        "correlation": float(np.mean(corr)),
        "rmse": float(np.mean(rmse)),
        "rmse_centred": float(np.mean(centred)),
        "gv_ratio": float(np.mean(gv)),
    }
    if shape_model is not None:
        model, pose = shape_model
        dim = min(ref.shape[1], syn.shape[1])
        lr, ls = landmarks(model, ref[:n, :dim], pose), landmarks(model, syn[:n, :dim], pose)
        px = float(np.linalg.norm(lr - ls, axis=2).mean())
        out["landmark_px"] = px
        if iod:
            out["landmark_iod"] = 100.0 * px / iod
    return out


SCORE_KEYS = ("correlation", "rmse", "rmse_centred", "gv_ratio", "landmark_px", "landmark_iod")


def system_scores(
    refs: dict[str, np.ndarray],
    syns: dict[str, np.ndarray],
    num_coefficients: int = 5,
    shape_model=None,
    iod: float | None = None,
) -> dict:
    missing = sorted(set(refs) - set(syns))
    if missing:
        raise ValueError(f"no synthesis for {len(missing)} reference utterance(s), e.g. {missing[0]}")
    per = {u: utterance_scores(refs[u], syns[u], num_coefficients, shape_model, iod) for u in sorted(refs)}
    out = {"utterances": len(per), "coefficients": num_coefficients, "per_utterance": per}
    for key in SCORE_KEYS:
        v = np.array([p[key] for p in per.values() if key in p])
        if len(v):
            out[key] = {"mean": float(v.mean()), "std": float(v.std())}
    return out

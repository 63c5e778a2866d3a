"""Minimum generation error training (Wu & Wang 2006): the loss taken on the MLPG trajectory.

Given the variances (the training outputs', fixed), MLPG is linear in the predicted static + delta +
delta-delta means: per static dimension j, c_j = A_j^-1 W' P_j mu_j, with A_j = W' P_j W banded
(:func:`vsynth.mlpg.banded_normal_equations`). :class:`MlpgFunction` is that map as a torch
function: its forward pass is :func:`vsynth.mlpg.mlpg`, its backward pass the transpose,
dL/dmu = P W A^-1 dL/dc (A is symmetric), solved with the same banded Cholesky, so that gradients
flow from the trajectory's error into the network at the cost of two banded solves.
"""

from __future__ import annotations

import numpy as np
import torch

from vsynth.features.outputs import DELTA_WINDOWS
from vsynth.mlpg import _solve_banded, banded_normal_equations

EDGE_VARIANCE = 1e12  # what mlpg gives the deltas of the first and last frames (their windows run off)


def mlpg_transpose(grad_c: np.ndarray, variances: np.ndarray, bands: np.ndarray) -> np.ndarray:
    """dL/dmu (T, 3D) from dL/dc (T, D): P W A^-1 dL/dc, where (W_k g)[t] = sum_o w_k[o] g[t + o]
    over the taps inside the utterance (as the normal equations drop them)."""
    t, d = grad_c.shape
    g = _solve_banded(bands, np.asarray(grad_c, np.float64))
    var = np.broadcast_to(np.asarray(variances, np.float64), (t, 3 * d)).copy()
    var[[0, -1], d:] = EDGE_VARIANCE
    prec = 1.0 / var
    padded = np.zeros((t + 2, d))
    padded[1:-1] = g
    out = np.empty((t, 3 * d))
    for k, w in enumerate(DELTA_WINDOWS):
        wg = sum(w[o + 1] * padded[1 + o : 1 + o + t] for o in (-1, 0, 1))
        out[:, k * d : (k + 1) * d] = prec[:, k * d : (k + 1) * d] * wg
    return out


class MlpgFunction(torch.autograd.Function):
    """statics (T, D) = MLPG(means (T, 3D)) for fixed variances (3D,), differentiable in the means."""

    @staticmethod
    def forward(ctx, means: torch.Tensor, variances: np.ndarray) -> torch.Tensor:
        mu = means.detach().cpu().numpy().astype(np.float64)
        bands, b = banded_normal_equations(mu, variances)
        ctx.bands, ctx.variances = bands, variances
        return torch.from_numpy(_solve_banded(bands, b)).to(means.dtype)

    @staticmethod
    def backward(ctx, grad_c: torch.Tensor):
        grad = mlpg_transpose(grad_c.detach().cpu().numpy(), ctx.variances, ctx.bands)
        return torch.from_numpy(grad).to(grad_c.dtype), None


def mlpg_torch(means: torch.Tensor, variances: np.ndarray) -> torch.Tensor:
    return MlpgFunction.apply(means, np.asarray(variances, np.float64))


def generation_terms(
    pred: torch.Tensor, targets: torch.Tensor, lengths: list[int], mean: np.ndarray, std: np.ndarray
) -> tuple[torch.Tensor, torch.Tensor]:
    """The MGE terms of a padded batch (B, T, 3D) of z-normalised predictions and targets: per
    utterance the MLPG trajectory of the de-normalised predictions against the reference statics:
    (the squared error in units of each dimension's training deviation, averaged over the batch's
    frames and dimensions; the mean over utterances and dimensions of the squared log ratio of the
    trajectory's variance over the utterance to the reference's, the term against over-smoothing)."""
    d = pred.shape[2] // 3
    mean_t = torch.as_tensor(mean, dtype=pred.dtype)
    std_t = torch.as_tensor(std, dtype=pred.dtype)
    var = np.asarray(std, np.float64) ** 2
    total = pred.new_zeros(())
    spread = pred.new_zeros(())
    for i, n in enumerate(lengths):
        c = mlpg_torch(pred[i, :n] * std_t + mean_t, var)
        z = (c - mean_t[:d]) / std_t[:d]  # the trajectory in the targets' normalised units
        ref = targets[i, :n, :d]
        total = total + ((z - ref) ** 2).sum()
        if n > 1:
            ratio = torch.log(z.var(0, unbiased=False) + 1e-4) - torch.log(ref.var(0, unbiased=False) + 1e-4)
            spread = spread + (ratio**2).mean()
    return total / (sum(lengths) * d), spread / len(lengths)


def frame_loss(pred: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The frame MSE of a padded batch over its real frames and every output dimension."""
    err = ((pred - targets) ** 2) * mask[..., None]
    return err.sum() / (mask.sum() * pred.shape[2])

"""Decision-tree clustering of full-context states with the MDL stopping criterion (Shinoda and
Watanabe 2000), as HTS's HHEd does it with ``-m``.

Every context carries the sufficient statistics of one diagonal Gaussian: occupancy, sum and sum of
squares. A node's log likelihood with its ML Gaussian is ``-occ/2 * (D (1 + log 2 pi) + sum log
var)``. A leaf is split on the question with the largest gain in log likelihood, provided both
children keep at least ``min_occupancy``, and only while the gain exceeds the description length of
the new leaf's parameters, ``mdl_factor * (2D / 2) * log W`` (2D parameters, W the root's
occupancy). As every split is decided on its own node, the tree does not depend on the order in
which leaves are visited; ties go to the first question of the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Tree:
    """Nodes in preorder: ``question[n]`` (-1 at a leaf), ``yes[n]``/``no[n]`` children, ``leaf[n]``
    (the leaf index, -1 inside)."""

    question: np.ndarray
    yes: np.ndarray
    no: np.ndarray
    leaf: np.ndarray

    @property
    def num_leaves(self) -> int:
        return int((self.leaf >= 0).sum())

    def leaves_of(self, answers: np.ndarray) -> np.ndarray:
        """Leaf of each row of ``answers`` (contexts x questions, bool)."""
        out = np.empty(len(answers), np.int64)
        for i, row in enumerate(answers):
            n = 0
            while self.question[n] >= 0:
                n = self.yes[n] if row[self.question[n]] else self.no[n]
            out[i] = self.leaf[n]
        return out

    def used_questions(self) -> list[int]:
        return [int(q) for q in self.question if q >= 0]

    def to_arrays(self, prefix: str) -> dict:
        return {f"{prefix}_{k}": getattr(self, k) for k in ("question", "yes", "no", "leaf")}

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> "Tree":
        return cls(*(np.asarray(arrays[f"{prefix}_{k}"]) for k in ("question", "yes", "no", "leaf")))


def ml_gaussian(occ, total, total_sq, var_floor) -> tuple[np.ndarray, np.ndarray]:
    """ML mean and variance (floored) of each row's statistics: ``occ`` (n,), ``total``/``total_sq``
    (n, D). Rows with no occupancy give values of no meaning, for the caller to mask."""
    safe = np.maximum(np.asarray(occ, np.float64), 1e-12)[:, None]
    with np.errstate(over="ignore", invalid="ignore"):
        mean = total / safe
        return mean, np.maximum(total_sq / safe - mean * mean, var_floor)


def node_loglik(occ, total, total_sq, var_floor) -> np.ndarray:
    """Log likelihood of the data of each row under its ML diagonal Gaussian (variance floored).
    ``occ`` (n,), ``total``/``total_sq`` (n, D); rows with no occupancy give 0."""
    occ = np.asarray(occ, np.float64)
    _, var = ml_gaussian(occ, total, total_sq, var_floor)
    dim = total.shape[1]
    return np.where(occ > 0, -0.5 * occ * (dim * (1.0 + math.log(2.0 * math.pi)) + np.log(var).sum(1)), 0.0)


@dataclass
class SplitLog:
    leaves: int
    splits: int
    gain: float  # total log-likelihood gain of the splits
    threshold: float  # the MDL threshold a split had to pass
    questions: dict  # question index -> times used


def build_tree(
    answers: np.ndarray,
    occ: np.ndarray,
    total: np.ndarray,
    total_sq: np.ndarray,
    var_floor: np.ndarray,
    mdl_factor: float = 1.0,
    min_occupancy: float = 10.0,
) -> tuple[Tree, np.ndarray, SplitLog]:
    """Cluster the contexts (rows): ``answers`` (n, Q) bool, statistics (n,), (n, D), (n, D).
    Returns the tree, the leaf of each context and a summary."""
    answers = np.asarray(answers, bool)
    n, dim = total.shape
    occ = np.asarray(occ, np.float64)
    stats = np.hstack([occ[:, None], total, total_sq])
    root_occ = float(occ.sum())
    threshold = mdl_factor * dim * math.log(max(root_occ, 2.0))
    aq = answers.astype(np.float64)
    question, yes, no, leaf = [], [], [], []
    leaf_of = np.empty(n, np.int64)
    used: dict[int, int] = {}
    gain_total = 0.0
    num_leaves = 0
    stack = [(np.arange(n), None, None)]  # (contexts, parent node, branch)
    while stack:
        idx, parent, branch = stack.pop()
        node = len(question)
        question.append(-1)
        yes.append(-1)
        no.append(-1)
        leaf.append(-1)
        if parent is not None:
            (yes if branch else no)[parent] = node
        s = stats[idx]
        tot = s.sum(0)
        best_q, best_gain = -1, threshold
        if len(idx) > 1 and tot[0] >= 2 * min_occupancy:
            ys = aq[idx].T @ s  # (Q, 1 + 2D): statistics of the "yes" side of every question
            ns = tot[None, :] - ys
            ok = (ys[:, 0] >= min_occupancy) & (ns[:, 0] >= min_occupancy)
            if ok.any():
                here = node_loglik(tot[None, 0], tot[None, 1 : 1 + dim], tot[None, 1 + dim :], var_floor)[0]
                gains = (
                    node_loglik(ys[:, 0], ys[:, 1 : 1 + dim], ys[:, 1 + dim :], var_floor)
                    + node_loglik(ns[:, 0], ns[:, 1 : 1 + dim], ns[:, 1 + dim :], var_floor)
                    - here
                )
                gains = np.where(ok, gains, -np.inf)
                q = int(np.argmax(gains))
                if gains[q] > threshold:
                    best_q, best_gain = q, float(gains[q])
        if best_q < 0:
            leaf[node] = num_leaves
            leaf_of[idx] = num_leaves
            num_leaves += 1
            continue
        question[node] = best_q
        used[best_q] = used.get(best_q, 0) + 1
        gain_total += best_gain
        mask = answers[idx, best_q]
        stack.append((idx[~mask], node, False))  # popped second
        stack.append((idx[mask], node, True))
    tree = Tree(*(np.array(a, np.int64) for a in (question, yes, no, leaf)))
    return tree, leaf_of, SplitLog(tree.num_leaves, sum(used.values()), gain_total, threshold, used)

"""Articulation of the synthetic speaker: per-phone targets blended by dominance functions.

Five articulatory parameters drive the face: lip aperture (inner lip gap, 0 closed .. 1 wide open),
lip spread (-1 rounded .. +1 spread), protrusion (0 .. 1), jaw opening (0 .. 1) and teeth
visibility (0 .. 1). Coarticulation follows Cohen & Massaro (1993): every phone segment s has, for
each parameter, a target T_s and a dominance D_s(t) = alpha_s * exp(-(tau / sigma_s)^2), where tau is
the distance from t to the central 80% of the segment (0 inside it). The parameter at time t is
sum_s D_s(t) T_s / sum_s D_s(t), so a phone's shape depends on its neighbours, and strongly
dominant segments (the closure of p, b, m) reach their targets whatever surrounds them.
"""

from __future__ import annotations

import numpy as np

from vsynth.data.ctm import Segment

PARAMETERS = ("aperture", "spread", "protrusion", "jaw", "teeth")
APERTURE, SPREAD, PROTRUSION, JAW, TEETH = range(5)
CORE_FRACTION = 0.8  # share of a segment, about its centre, where its dominance is full

# Targets: aperture, spread, protrusion, jaw, teeth.
TARGETS: dict[str, tuple[float, float, float, float, float]] = {
    "sil": (0.04, 0.0, 0.1, 0.05, 0.0),
    "sp": (0.10, 0.0, 0.1, 0.10, 0.1),
    "p": (0.0, 0.0, 0.15, 0.15, 0.0),
    "b": (0.0, 0.0, 0.15, 0.15, 0.0),
    "m": (0.0, 0.0, 0.15, 0.15, 0.0),
    "f": (0.15, 0.1, 0.0, 0.15, 0.9),
    "v": (0.15, 0.1, 0.0, 0.15, 0.9),
    "th": (0.25, 0.1, 0.0, 0.2, 0.8),
    "dh": (0.25, 0.1, 0.0, 0.2, 0.8),
    "t": (0.30, 0.2, 0.1, 0.25, 0.6),
    "d": (0.30, 0.2, 0.1, 0.25, 0.6),
    "n": (0.30, 0.2, 0.1, 0.25, 0.6),
    "l": (0.32, 0.2, 0.1, 0.3, 0.5),
    "s": (0.15, 0.4, 0.05, 0.1, 0.9),
    "z": (0.15, 0.4, 0.05, 0.1, 0.9),
    "sh": (0.25, -0.4, 0.8, 0.15, 0.7),
    "zh": (0.25, -0.4, 0.8, 0.15, 0.7),
    "ch": (0.22, -0.4, 0.8, 0.15, 0.7),
    "jh": (0.22, -0.4, 0.8, 0.15, 0.7),
    "k": (0.35, 0.1, 0.1, 0.3, 0.4),
    "g": (0.35, 0.1, 0.1, 0.3, 0.4),
    "ng": (0.35, 0.1, 0.1, 0.3, 0.4),
    "hh": (0.45, 0.0, 0.1, 0.35, 0.3),
    "r": (0.30, -0.3, 0.6, 0.2, 0.3),
    "w": (0.12, -0.9, 0.95, 0.15, 0.0),
    "y": (0.25, 0.5, 0.0, 0.15, 0.6),
    "aa": (0.95, 0.2, 0.0, 0.95, 0.3),
    "ae": (0.85, 0.6, 0.0, 0.8, 0.5),
    "ah": (0.60, 0.2, 0.1, 0.55, 0.4),
    "ao": (0.78, -0.5, 0.6, 0.8, 0.2),
    "aw": (0.75, -0.2, 0.4, 0.7, 0.3),
    "ay": (0.75, 0.3, 0.05, 0.7, 0.4),
    "eh": (0.55, 0.5, 0.0, 0.45, 0.6),
    "er": (0.35, -0.3, 0.5, 0.3, 0.3),
    "ey": (0.45, 0.6, 0.0, 0.35, 0.7),
    "ih": (0.35, 0.6, 0.0, 0.25, 0.7),
    "iy": (0.25, 0.9, 0.0, 0.15, 0.8),
    "ow": (0.45, -0.7, 0.8, 0.45, 0.1),
    "oy": (0.50, -0.5, 0.7, 0.5, 0.2),
    "uh": (0.30, -0.6, 0.7, 0.3, 0.1),
    "uw": (0.15, -0.9, 0.95, 0.2, 0.0),
}

_BILABIALS = {"p", "b", "m"}
_LABIODENTALS = {"f", "v"}
_ROUNDED = {"uw", "w", "ow", "oy", "ao", "uh", "sh", "zh", "ch", "jh", "r", "er"}
_WEAK = {"hh", "sp"}


def dominance_parameters(phone: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-parameter dominance magnitude alpha and width sigma (seconds) of a phone."""
    alpha = np.ones(len(PARAMETERS))
    sigma = np.full(len(PARAMETERS), 0.05)
    if phone in _BILABIALS:
        alpha[APERTURE] = 10.0
        sigma[APERTURE] = 0.025
    if phone in _LABIODENTALS:
        alpha[[APERTURE, TEETH]] = 6.0
        sigma[[APERTURE, TEETH]] = 0.025
    if phone in _ROUNDED:
        alpha[[SPREAD, PROTRUSION]] = 3.0
        sigma[[SPREAD, PROTRUSION]] = 0.08  # anticipatory rounding reaches several phones ahead
    if phone in _WEAK:
        alpha[:] = 0.3
    if phone == "sil":
        sigma[:] = 0.03
    return alpha, sigma


def articulate(phones: list[Segment], times: np.ndarray) -> np.ndarray:
    """Articulatory parameters (len(times), 5) at ``times`` (seconds) for a phone sequence."""
    times = np.asarray(times, dtype=float)
    targets = np.array([TARGETS[s.symbol] for s in phones])  # (S, 5)
    alphas, sigmas = zip(*(dominance_parameters(s.symbol) for s in phones))
    alpha, sigma = np.array(alphas), np.array(sigmas)  # (S, 5)
    centre = np.array([(s.start + s.end) / 2 for s in phones])
    half_core = np.array([CORE_FRACTION * (s.end - s.start) / 2 for s in phones])
    tau = np.maximum(np.abs(times[:, None] - centre[None, :]) - half_core[None, :], 0.0)  # (T, S)
    dom = alpha[None] * np.exp(-((tau[:, :, None] / sigma[None]) ** 2))  # (T, S, 5)
    dom = np.maximum(dom, 1e-12)
    return (dom * targets[None]).sum(axis=1) / dom.sum(axis=1)


def phone_centre_values(phones: list[Segment], parameter: int) -> list[tuple[str, float]]:
    """The value of one parameter at the centre of every phone: (symbol, value)."""
    centres = np.array([(s.start + s.end) / 2 for s in phones])
    values = articulate(phones, centres)[:, parameter]
    return [(s.symbol, float(v)) for s, v in zip(phones, values)]

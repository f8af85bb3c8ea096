"""Per-track class posterior from the detectors' class probabilities."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .config import ClassConfig
from .types import Detection


def likelihood_matrix(probs: Sequence[Mapping[str, float]], cfg: ClassConfig) -> np.ndarray:
    """The detections' class likelihoods over cfg.names, (n, C), floored at prob_floor
    (classes a detection omits too)."""
    v = np.array([[p.get(name, 0.0) for name in cfg.names] for p in probs], dtype=float)
    return np.maximum(v.reshape(len(probs), len(cfg.names)), cfg.prob_floor)


def initial_posterior(lik: np.ndarray) -> np.ndarray:
    """Posterior after the first detection: the normalised likelihood (uniform prior)."""
    return lik / lik.sum(axis=-1, keepdims=True)


def update_posterior(post: np.ndarray, lik: np.ndarray, cfg: ClassConfig) -> np.ndarray:
    """p(c) <- normalise(((1 - eps) p(c) + eps / C) * l(c)), eps = forgetting (batched over rows)."""
    C = post.shape[-1]
    mixed = (1.0 - cfg.forgetting) * post + cfg.forgetting / C
    new = mixed * lik
    return new / new.sum(axis=-1, keepdims=True)


def detection_probs(det: Detection, index: int, names: Sequence[str]) -> Mapping[str, float]:
    """A detection's class probabilities as the tracker uses them: its `probs`, or, where it has
    none, its `cls` as certain (not a uniform tie that the first class would win). A class
    outside `names` is refused by name (a typo or another model's class set)."""
    unknown = sorted({*det.probs, *([det.cls] if det.cls is not None else [])} - set(names))
    if unknown:
        raise ValueError(f"detection {index} has class {unknown[0]!r}, not one of the tracker's "
                         f"classes {list(names)}")
    if det.probs:
        return det.probs
    return {det.cls: 1.0} if det.cls is not None else {}

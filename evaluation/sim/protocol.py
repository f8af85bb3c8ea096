"""The DROW annotation protocol: which scans of a recording carry annotations.

Scan index i (0-based, within its recording) is annotated iff it lies in every `batch_every`-th
batch of `batch_size` scans and is every `scan_every`-th scan of that batch:
``(i // 100) % 4 == 0 and (i % 100) % 5 == 0`` with the DROW values (20 per annotated batch, 5 %).
"""

from __future__ import annotations

import numpy as np

from evaluation.sim.config import ProtocolConfig


def is_annotated(i: int, cfg: ProtocolConfig = ProtocolConfig()) -> bool:
    """Whether scan index i of a recording is annotated (always, with `annotate_all`)."""
    if i < 0:
        raise ValueError(f"scan index must be >= 0, got {i}")
    if cfg.annotate_all:
        return True
    return (i // cfg.batch_size) % cfg.batch_every == 0 and (i % cfg.batch_size) % cfg.scan_every == 0


def annotated_indices(n: int, cfg: ProtocolConfig = ProtocolConfig()) -> np.ndarray:
    """Indices of the annotated scans among the first n of a recording."""
    return np.array([i for i in range(n) if is_annotated(i, cfg)], dtype=np.intp)

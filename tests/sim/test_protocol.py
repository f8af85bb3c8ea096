"""The DROW annotation protocol: batches of 100, every 5th scan, every 4th batch."""

import numpy as np
import pytest

from evaluation.sim.config import ProtocolConfig
from evaluation.sim.protocol import annotated_indices, is_annotated


def test_counts_and_indices():
    idx = annotated_indices(1000)
    # batches 0, 4, 8 of the ten are annotated, 20 scans each
    assert idx.size == 60
    expected = [b * 100 + s for b in (0, 4, 8) for s in range(0, 100, 5)]
    assert idx.tolist() == expected
    assert annotated_indices(400).size == 20
    assert annotated_indices(4000).size == 200  # 5 % over whole cycles of 4 batches
    assert annotated_indices(100_000).size == 5000


def test_single_scans():
    assert is_annotated(0) and is_annotated(5) and is_annotated(95) and is_annotated(400)
    assert not is_annotated(1) and not is_annotated(100) and not is_annotated(105)
    assert not is_annotated(399) and is_annotated(895)
    with pytest.raises(ValueError):
        is_annotated(-1)


def test_annotate_all_switch():
    cfg = ProtocolConfig(annotate_all=True)
    assert annotated_indices(250, cfg).tolist() == list(range(250))


def test_other_protocol_parameters():
    cfg = ProtocolConfig(batch_size=10, scan_every=2, batch_every=2)
    assert annotated_indices(40, cfg).tolist() == [0, 2, 4, 6, 8, 20, 22, 24, 26, 28]
    assert np.all(annotated_indices(40, cfg) % 2 == 0)

"""Property-based: invariants of `Tracker.step` over random scan sequences (issue 12, item 4).

Random stamps (repeats, going back, huge jumps, the odd NaN), random sources, random
detections and a few configurations (the default, GNN, CV, M-of-N, tiny work caps so the
degraded path runs). Registered twice (tests/property/twice.py): a fast derandomized run of
40 sequences and a `-m slow` twin of 10,000.
"""

import math

import numpy as np
import pytest
from hypothesis import strategies as st

from drow_track.config import TrackerConfig, config_from_mapping
from drow_track.tracker import Tracker
from drow_track.types import Detection, FieldOfView, TrackStatus
from tests.property.twice import fast_and_slow

NAMES = TrackerConfig().classes.names
SOURCES = (None, "laser_front", "laser_rear")


def _cfg(**parts) -> TrackerConfig:
    base = TrackerConfig().model_dump()
    for section, values in parts.items():
        base[section] = {**base[section], **values}
    return config_from_mapping(base)


CONFIGS = {
    "default": TrackerConfig(),
    "gnn": TrackerConfig().gnn(),
    "cv_m_of_n": _cfg(motion={"model": "cv"}, lifecycle={"confirm_mode": "m_of_n"}),
    "tiny_caps": _cfg(association={"max_gate_detections": 2, "max_cluster_tracks": 2,
                                   "max_cluster_detections": 3, "max_murty_tracks": 3}),
}

coord = st.one_of(st.floats(-3.0, 3.0), st.floats(-50.0, 50.0))
probs = st.dictionaries(st.sampled_from(NAMES), st.floats(0.0, 1.0), max_size=len(NAMES))
detection = st.builds(Detection, x=coord, y=coord, score=st.floats(0.0, 1.0), probs=probs)
stamp_move = st.one_of(
    st.just(0.0),  # repeat
    st.floats(0.0, 0.2),  # a normal scan period
    st.floats(-1.0, 0.0),  # going back
    st.floats(0.2, 30.0),  # a gap
    st.sampled_from([1e6, 1e300, -1e300, math.nan, math.inf]),  # absurd: an absolute stamp
)
step = st.tuples(
    stamp_move,
    st.lists(detection, max_size=12),
    st.sampled_from(SOURCES),
    st.booleans(),
    st.one_of(st.none(), st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))),
    st.one_of(st.none(), st.builds(FieldOfView, x=st.floats(-5.0, 5.0), y=st.floats(-5.0, 5.0),
                                   heading=st.floats(-math.pi, math.pi),
                                   angle_min=st.floats(-math.pi, 0.0),
                                   angle_max=st.floats(0.0, math.pi),
                                   range_max=st.floats(0.5, 30.0))),
)


def check_tracks(tracks, config: TrackerConfig) -> None:
    ids = [t.id for t in tracks]
    assert len(set(ids)) == len(ids)
    for t in tracks:
        assert (t.id > 0) == (t.status is not TrackStatus.TENTATIVE)
        assert t.state.shape == (4,) and np.isfinite(t.state).all()
        P = t.covariance
        assert P.shape == (4, 4) and np.isfinite(P).all()
        assert np.allclose(P, P.T, rtol=1e-9, atol=1e-12)
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() >= -1e-9 * max(1.0, np.abs(P).max())
        assert set(t.class_probs) == set(config.classes.names)
        assert abs(sum(t.class_probs.values()) - 1.0) <= 1e-6
        assert all(0.0 <= p <= 1.0 for p in t.class_probs.values())
        assert 0.0 <= t.confidence <= 1.0 and math.isfinite(t.confidence)
        assert t.age >= 1 and t.hits >= 1 and t.misses >= 0


def run_sequence(config_name: str, steps) -> None:
    config = CONFIGS[config_name]
    tr = Tracker(config)
    now, last = None, {}  # the model of what must be refused
    t_prev = 0.0
    for move, dets, source, tentative, sensor, fov in steps:
        stamp = move if abs(move) >= 1e6 or not math.isfinite(move) else t_prev + move
        refused_before = tr.out_of_order
        if not math.isfinite(stamp):
            with pytest.raises(ValueError, match="stamp"):
                tr.step(stamp, dets, tentative, sensor, source=source, field_of_view=fov)
            assert tr.out_of_order == refused_before and tr.stamp == now
            continue
        out = tr.step(stamp, dets, tentative, sensor, source=source, field_of_view=fov)
        refuse = now is not None and (stamp < now or last.get(source) == stamp)
        assert tr.out_of_order == refused_before + refuse
        if not refuse:
            now, last[source], t_prev = stamp, stamp, stamp
        assert tr.stamp == now
        check_tracks(out, config)
        if not tentative:
            assert all(t.status is not TrackStatus.TENTATIVE for t in out)
        L = tr.leaves
        for a in (L.x, L.P, L.mu, L.score, L.evidence, L.cls):
            assert np.isfinite(a).all()
        assert np.allclose(L.cls.sum(-1), 1.0, atol=1e-6) and np.allclose(L.mu.sum(-1), 1.0)


configs = st.sampled_from(sorted(CONFIGS))

test_step_invariants, test_step_invariants_slow = fast_and_slow(
    configs, st.lists(step, min_size=1, max_size=16), fast=40,
)(run_sequence)

import logging

import numpy as np
import pytest

from drow_track.config import TrackerConfig
from evaluation.mot import mot_metrics
from evaluation.scenarios import scenario
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import STEADY


def run(sc, cfg=None):
    tr = Tracker(cfg or STEADY)
    return tr, [tr.step(t, d, sensor=(0.0, 0.0)) for t, d in zip(sc.stamps, sc.scans)]


@pytest.mark.parametrize("name", ["crossing", "occlusion", "side_by_side"])
def test_mht_fewer_id_switches_than_gnn(name):
    mht = gnn = 0
    for seed in range(6):
        sc = scenario(name, seed=seed)
        mht += mot_metrics(sc, run(sc)[1])["num_switches"]
        gnn += mot_metrics(sc, run(sc, STEADY.gnn())[1])["num_switches"]
    assert mht < gnn, (name, mht, gnn)


def test_velocity_converges_on_straight_motion():
    sc = scenario("straight", seed=3)
    _, frames = run(sc)
    true_v = np.array([0.3, 1.0])
    errs = [np.linalg.norm(f[0].velocity - true_v) for f in frames[-30:] if len(f) == 1]
    assert len(errs) >= 25
    assert np.mean(errs) < 0.3
    first = [np.linalg.norm(f[0].velocity - true_v) for f in frames[:8] if f]
    assert np.mean(errs) < np.mean(first)
    m = mot_metrics(sc, frames)
    assert m["num_switches"] == 0 and m["mota"] > 0.9


def test_stationary_object_confirmed_and_kept():
    sc = scenario("stationary", seed=2, clutter=2.0)
    _, frames = run(sc)
    ids = {t.id for f in frames[5:] for t in f if np.linalg.norm(t.position - sc.truth[0, 0]) < 0.5}
    assert len(ids) == 1
    the_id = ids.pop()
    for f in frames[5:]:
        t = [t for t in f if t.id == the_id]
        assert t and t[0].status in (TrackStatus.CONFIRMED, TrackStatus.COASTING)
        assert np.linalg.norm(t[0].velocity) < 0.2


def test_out_of_order_stamp_refused_and_counted(caplog):
    tr = Tracker(STEADY)
    for t in (0.0, 0.1, 0.2):
        tr.step(t, [Detection(1.0, 1.0)])
    before = tr.step(0.3, [Detection(1.0, 1.0)])
    with caplog.at_level(logging.WARNING):
        again = tr.step(0.25, [Detection(5.0, 5.0)])
    assert tr.out_of_order == 1 and "out-of-order" in caplog.text
    assert [t.id for t in again] == [t.id for t in before] and tr.stamp == 0.3
    tr.step(0.3, [], source="rear")  # an equal stamp from another sensor is fine ...
    assert tr.out_of_order == 1
    tr.step(0.3, [])  # ... a repeat from the same sensor is refused (issue 12)
    assert tr.out_of_order == 2


def test_empty_scans_and_deletion_after_misses():
    tr = Tracker(STEADY)
    t = 0.0
    for _ in range(10):
        out = tr.step(t, [Detection(2.0, 0.0, 0.9, {"walker": 0.9})])
        t += 0.08
    assert len(out) == 1 and out[0].status is TrackStatus.CONFIRMED
    out = tr.step(t, [])
    assert len(out) == 1 and out[0].status is TrackStatus.COASTING and out[0].misses == 1
    coast = TrackerConfig().lifecycle.coast_young_s
    for _ in range(int(coast / 0.08) + 3):
        t += 0.08
        out = tr.step(t, [])
    assert out == [] and len(tr.leaves) == 0
    assert tr.step(t + 0.1, []) == []


def test_class_posterior_converges_to_detected_class():
    sc = scenario("straight", seed=4)  # seed 4: the object is a "walker"
    assert sc.classes[0] == "walker"
    _, frames = run(sc)
    last = frames[-1][0]
    assert last.class_name == "walker" and last.class_probs["walker"] > 0.8
    assert sum(last.class_probs.values()) == pytest.approx(1.0)
    assert set(last.class_probs) == {"wheelchair", "walker", "person"}


def test_track_fields():
    sc = scenario("straight", seed=0)
    _, frames = run(sc)
    t = frames[-1][0]
    assert t.covariance.shape == (4, 4) and np.allclose(t.covariance, t.covariance.T)
    assert np.all(np.linalg.eigvalsh(t.covariance) > 0)
    assert 0.0 <= t.confidence <= 1.0 and t.age >= t.hits + t.misses - 1
    assert t.hits > 50


def test_cv_model_tracks_too():
    sc = scenario("crossing", seed=1)
    cfg = STEADY.model_copy(
        update={"motion": TrackerConfig().motion.model_copy(update={"model": "cv"})})
    _, frames = run(sc, cfg)
    assert mot_metrics(sc, frames)["mota"] > 0.8


def test_nan_stamp_and_detection_rejected():
    with pytest.raises(ValueError, match="finite"):
        Detection(float("nan"), 0.0)
    with pytest.raises(ValueError, match="stamp"):
        Tracker(STEADY).step(float("nan"), [])


def test_public_ids_consecutive_in_confirmation_order():
    """Clutter trial tracks use no public id: ids are 1, 2, 3, ... as tracks get confirmed."""
    from evaluation.scenarios import many_targets

    sc = many_targets(10, seed=1, clutter=20.0)
    tr = Tracker(STEADY)
    first_seen = []
    for t, d in zip(sc.stamps, sc.scans):
        everything = tr.step(t, d, include_tentative=True)
        shown = [x for x in everything if x.status is not TrackStatus.TENTATIVE]
        assert all(x.id > 0 for x in shown)
        for x in shown:
            if x.id not in first_seen:
                first_seen.append(x.id)
        tentative = [x.id for x in everything if x.status is TrackStatus.TENTATIVE]
        assert all(i < 0 for i in tentative) and len(set(tentative)) == len(tentative)
    assert first_seen == list(range(1, len(first_seen) + 1))
    assert 10 <= len(first_seen) <= 20
    assert tr._next_tid > 10 * len(first_seen)  # clutter did start many trial tracks


def test_tentative_id_replaced_at_confirmation():
    tr = Tracker(STEADY)
    ids = []
    for k in range(8):
        out = tr.step(0.08 * k, [Detection(2.0, 0.0)], include_tentative=True)
        ids.append((out[0].status, out[0].id))
    assert ids[0][0] is TrackStatus.TENTATIVE and ids[0][1] < 0
    confirmed = [i for s, i in ids if s is TrackStatus.CONFIRMED]
    assert confirmed and set(confirmed) == {1}
    assert {i for s, i in ids if s is TrackStatus.TENTATIVE} == {ids[0][1]}


def test_mht_at_least_as_good_as_gnn_on_stop_and_go():
    """A person who stops and walks on keeps one track (the mature track's per-model gate)."""
    tot = {"mht": np.zeros(3), "gnn": np.zeros(3)}
    for seed in range(10):
        sc = scenario("stop_and_go", seed=seed)
        for label, cfg in (("mht", STEADY), ("gnn", STEADY.gnn())):
            m = mot_metrics(sc, run(sc, cfg)[1])
            tot[label] += [m["num_switches"], m["mota"], m["idf1"]]
    (sw_m, mota_m, idf1_m), (sw_g, mota_g, idf1_g) = tot["mht"], tot["gnn"]
    assert sw_m <= sw_g and sw_m <= 1, tot
    assert mota_m >= mota_g - 1e-9 and idf1_m >= idf1_g - 1e-9, tot
    assert mota_m / 10 > 0.93 and idf1_m / 10 > 0.95, tot


def test_a_detection_class_without_probs_is_that_class_and_unknown_classes_are_refused():
    tr = Tracker(STEADY)
    for k in range(8):
        out = tr.step(0.08 * k, [Detection(2.0, 0.0, 0.9, cls="person")])
    assert len(out) == 1 and out[0].class_name == "person"
    assert out[0].class_probs["person"] > 0.9
    with pytest.raises(ValueError, match="detection 1 has class 'dog'"):
        tr.step(1.0, [Detection(2.0, 0.0, 0.9, cls="person"), Detection(1.0, 0.0, 0.9, cls="dog")])
    with pytest.raises(ValueError, match="class 'cat'"):
        tr.step(1.1, [Detection(2.0, 0.0, 0.9, {"cat": 0.5, "person": 0.5})])


def test_a_track_knows_when_it_was_last_seen():
    tr = Tracker(STEADY)
    for k in range(8):
        out = tr.step(0.1 * k, [Detection(2.0, 0.0, 0.9, {"person": 0.9})])
    assert out[0].last_seen == pytest.approx(0.7)
    out = tr.step(0.8, [])
    assert out[0].last_seen == pytest.approx(0.7) and out[0].misses == 1

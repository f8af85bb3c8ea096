"""evaluation.dont_care: unlabelled objects as don't care in precision/recall, and objects by
kind (just born, after a gap, sparse); compare's block bootstrap and MOT differences."""

import math

import numpy as np
import pytest

from drow_detect.data.ground_truth import GtFrame, GtObject
from evaluation.compare import block_resample, mot_chunks
from evaluation.dont_care import object_kinds, without_dont_care
from evaluation.frames import DetArrays


def _dets(xy, scores=None):
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    k = len(xy)
    return DetArrays(xy, np.asarray(scores if scores is not None else np.linspace(0.9, 0.1, k)),
                     ("person",) * k, np.tile([0.0, 0.0, 1.0], (k, 1)))


def test_a_dont_care_object_takes_one_detection_no_labelled_object_could_have():
    lab = [GtObject(1, "person", 0.0, 0.0)]
    hidden = [GtObject(2, "person", 0.3, 0.0)]
    # d0 on the labelled object, d1 between both (nearer the hidden one), d2 a second one near
    # the hidden object, d3 far from everything
    dets = _dets([[0.05, 0.0], [0.25, 0.0], [0.35, 0.05], [3.0, 3.0]])
    out = without_dont_care(dets, lab, hidden, 0.5)
    # d0 stays the labelled object's; the hidden object absorbs the nearer of d1/d2 (d1 at
    # 0.05, d2 at 0.071); d2 and the far d3 stay false positives
    np.testing.assert_allclose(out.xy, [[0.05, 0.0], [0.35, 0.05], [3.0, 3.0]])
    assert out.score.tolist() == [dets.score[0], dets.score[2], dets.score[3]]
    assert out.cls == ("person",) * 3 and out.probs.shape == (3, 3)
    assert without_dont_care(dets, lab, [], 0.5) is dets
    assert len(without_dont_care(_dets([[0.3, 0.0]]), [], hidden, 0.5).score) == 0


def test_a_dont_care_object_never_takes_a_labelled_objects_detection():
    lab = [GtObject(1, "person", 0.0, 0.0)]
    hidden = [GtObject(2, "person", 0.1, 0.0)]  # nearer to the only detection than lab is
    out = without_dont_care(_dets([[0.09, 0.0]]), lab, hidden, 0.5)
    assert len(out.score) == 1


def test_a_strong_detection_stays_the_labelled_objects_beside_a_dont_care_one():
    """The protocol matches in score order: the strong detection finds the labelled object at
    its threshold, so the don't-care object beside it must not take it (one assignment blind to
    scores would give the labelled object the weak one and drop the strong one)."""
    lab = [GtObject(1, "person", 0.0, 0.0)]
    hidden = [GtObject(2, "person", 0.35, 0.0)]
    dets = _dets([[0.15, 0.0], [-0.3, 0.0]], scores=[0.9, 0.3])
    out = without_dont_care(dets, lab, hidden, 0.5)
    assert out.score.tolist() == [0.9, 0.3]  # the weak one stays a false positive
    # the same weak detection near the don't-care object instead is taken by it
    dets = _dets([[0.15, 0.0], [0.5, 0.0]], scores=[0.9, 0.3])
    assert without_dont_care(dets, lab, hidden, 0.5).score.tolist() == [0.9]


def test_dont_care_objects_take_as_many_detections_as_they_can():
    """A chain of four don't-care objects 0.5 m apart, each detection just short of the next
    one: the nearest-first pairing would leave one out; all four are taken."""
    r = 0.5
    hidden = [GtObject(k + 2, "person", k * r, 0.0) for k in range(4)]
    dets = _dets([[r - 1e-6, 0.0], [2 * r - 1e-6, 0.0], [3 * r - 1e-6, 0.0],
                  [4 * r - 2e-6, 0.0]], scores=[0.5, 0.4, 0.3, 0.2])
    assert len(without_dont_care(dets, [], hidden, r).score) == 0


def test_tied_scores_do_not_make_the_result_hang_on_the_input_order():
    lab = [GtObject(1, "person", 0.0, 0.0)]
    hidden = [GtObject(2, "person", 0.6, 0.0)]
    one = without_dont_care(_dets([[0.2, 0.0], [-0.2, 0.0]], [0.5, 0.5]), lab, hidden, 0.5)
    two = without_dont_care(_dets([[-0.2, 0.0], [0.2, 0.0]], [0.5, 0.5]), lab, hidden, 0.5)
    # the one beside the don't-care object is its, the other the labelled object's
    assert one.xy.tolist() == two.xy.tolist() == [[-0.2, 0.0]]


def _gt(t, *objs):
    return (t, GtFrame(int(t * 10), t, tuple(objs)))


def test_object_kinds_by_hand():
    p = lambda i, n=20: GtObject(i, "person", 1.0, 0.0, vx=0.8, returns=n)  # walking
    dt = 0.1
    seq = [_gt(0.0, p(1)), _gt(0.1, p(1)), _gt(0.2, p(1), p(2, 6))]
    seq += [_gt(round(0.3 + k * dt, 3), p(1)) for k in range(10)]  # 0.3 .. 1.2: 2 hidden
    seq += [_gt(1.3, p(1), p(2, 6)), _gt(1.4, p(1, 8), p(2, 30))]
    seq += [_gt(2.5, p(2, 30))]  # 1.1 s after 1.4: a recording gap, histories restart
    kinds = object_kinds(seq, born_s=1.0, gap_s=1.0, sparse_returns=10, max_step_s=0.25)
    assert kinds[0] == {1: "just_born"} and kinds[9] == {1: "just_born"}  # 0.9 s
    assert kinds[10] == {1: "other"}  # 1.0 s after its first scan
    assert kinds[2] == {1: "just_born", 2: "just_born"}
    assert kinds[13] == {1: "other", 2: "after_gap"}  # back at 1.3 after 1.0 s hidden
    assert kinds[14] == {1: "sparse", 2: "after_gap"}
    assert kinds[15] == {2: "just_born"}
    assert object_kinds([(0.0, None), (0.1, GtFrame(1, 0.1))]) == [{}, {}]
    still = [_gt(round(k * dt, 3), GtObject(4, "wheelchair", 2.0, 1.0, vx=0.06, vy=0.06,
                                              returns=40)) for k in range(12)]
    assert object_kinds(still)[11] == {4: "standing"}  # 0.085 m/s, known for 1.1 s
    assert object_kinds(still, standing_mps=0.05)[11] == {4: "other"}


def test_object_kinds_with_unknown_returns_are_never_sparse():
    seq = [(k * 0.1, GtFrame(k, k * 0.1, (GtObject(3, "walker", 1, 1, vx=1.0),)))
           for k in range(15)]
    assert object_kinds(seq)[-1] == {3: "other"}


def test_block_resample_draws_runs_of_consecutive_frames():
    rng = np.random.default_rng(0)
    s = block_resample(100, 30, rng)
    assert len(s) == 100 and s.min() >= 0 and s.max() < 100
    for b in range(0, 90, 30):  # each block is consecutive
        assert np.all(np.diff(s[b:b + 30]) == 1)
    assert len(block_resample(10, 50, rng)) == 10 and set(block_resample(10, 50, rng)) == set(
        range(10))  # a block longer than the data is the data
    one = block_resample(1000, 1, np.random.default_rng(1))
    assert 550 < len(set(one.tolist())) < 720  # iid: about 63 % distinct


def test_mot_chunks_cut_by_time():
    from evaluation.mot import MotFrame

    frames = [MotFrame(10.0 + 0.5 * k) for k in range(9)]  # 10.0 .. 14.0
    chunks = mot_chunks(frames, 2.0)
    assert {k: [f.stamp for f in v] for k, v in chunks.items()} == {
        0: [10.0, 10.5, 11.0, 11.5], 1: [12.0, 12.5, 13.0, 13.5], 2: [14.0]}
    assert mot_chunks([], 2.0) == {}


def test_a_logs_view_drops_what_dont_care_objects_take_and_scores_one_kind():
    from pathlib import Path

    from drow_detect.data.ground_truth import Annotations
    from evaluation.compare import LogRun
    from evaluation.frames import AnnotatedFrame

    a, b = GtObject(1, "person", 2.0, 0.0), GtObject(2, "person", 0.0, 2.0)
    hidden = GtObject(3, "person", -2.0, 0.0, returns=2)
    gt = GtFrame(0, 0.0, (a, b), (hidden,))
    fr = AnnotatedFrame("f", 0, 0.0, "laser", Annotations.from_objects(0, gt.objects))
    dets = _dets([[2.0, 0.1], [0.1, 2.0], [-2.0, 0.1]])
    run = LogRun(Path("x.mcap"), [fr], {"single": [dets]}, {}, 0, {}, [gt], [{1: "sparse",
                                                                             2: "other"}])
    (f0,), (d0,) = run.view("single", 0.5, strict=True)
    assert f0 is fr and len(d0.score) == 3
    (f1,), (d1,) = run.view("single", 0.5)
    assert f1 is fr and len(d1.score) == 2 and d1.xy[:, 0].min() > 0  # the hidden one's gone
    (f2,), (d2,) = run.view("single", 0.5, kind="sparse")
    assert len(f2.annotations.xy("person")) == 1  # only object 1 is labelled
    assert len(d2.score) == 1 and d2.xy[0] == pytest.approx([2.0, 0.1])  # b's det: don't care


def test_mot_differences_of_a_perfect_tracker_against_none():
    from pathlib import Path

    from evaluation.compare import LogRun, mot_differences
    from evaluation.mot import MotFrame, ReportedTrack, TruthObject

    frames_a, frames_b = [], []
    for k in range(60):  # 6 s at 10 Hz, one object walking, pieces of 2 s
        t = 0.1 * k
        obj = (TruthObject(1, 1.0 + 0.1 * t, 0.0),)
        frames_a.append(MotFrame(t, obj, (ReportedTrack(7, 1.0 + 0.1 * t, 0.05),)))
        frames_b.append(MotFrame(t, obj, ()))
    run = LogRun(Path("x.mcap"), [], {}, {}, 0, {"tracked": frames_a, "tracked_gnn": frames_b},
                 [], [])
    d = mot_differences([run], 0.5, n=20, chunk_s=2.0)
    assert d["chunks"] == 3
    for name in ("mota", "idf1"):
        assert d[name]["difference"] == pytest.approx(1.0)
        assert d[name]["difference_whole_logs"] == pytest.approx(1.0)
        assert d[name]["ci95"] == pytest.approx([1.0, 1.0])
    assert d["num_switches"]["difference"] == 0
    empty = LogRun(Path("x.mcap"), [], {}, {}, 0, {}, [], [])
    assert mot_differences([empty], 0.5, n=5) is None

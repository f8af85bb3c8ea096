"""evaluation.mot on hand-worked cases: every expected number below is computed by hand."""

import math

import numpy as np
import pytest

from drow_track.types import Track, TrackStatus
from evaluation.mot import (
    MotFrame, ReportedTrack as T, TruthObject as O, mot_metrics, pool, reported_tracks,
    scenario_frames, score_recording, score_tracks, split_segments,
)
from evaluation.scenarios import scenario

R = 0.5  # max_dist (m)


def swap_miss_fp_frames() -> list[MotFrame]:
    """Objects A (id 1, at the origin, v (1, 0), person) and B (id 2, at (5, 0), no velocity,
    walker) over 5 frames 15 s apart (a minute). Track 10 follows A (0.1 m off) for frames 0-2,
    track 30 takes over (0.3 m off, v (1, 0.3), says walker) in frames 3-4: one ID switch.
    Track 20 follows B (0.2 m off) but misses frame 2: one miss, one fragmentation. Track 90
    (far from both) in frames 1 and 2: two false positives, one false track."""
    a, b = O(1, 0.0, 0.0, 1.0, 0.0, "person"), O(2, 5.0, 0.0, cls="walker")
    t10, t20 = T(10, 0.1, 0.0, 1.0, 0.0, "person"), T(20, 5.2, 0.0, cls="walker")
    t30, t90 = T(30, 0.3, 0.0, 1.0, 0.3, "walker"), T(90, 10.0, 10.0)
    tracks = [(t10, t20), (t10, t20, t90), (t10, t90), (t30, t20), (t30, t20)]
    return [MotFrame(15.0 * k, (a, b), tr) for k, tr in enumerate(tracks)]


def test_clear_mot_and_idf1_by_hand():
    r = score_tracks(swap_miss_fp_frames(), R)
    assert (r.num_objects, r.num_matches, r.num_switches) == (10, 8, 1)
    assert (r.num_misses, r.num_false_positives, r.num_fragmentations) == (1, 2, 1)
    assert r.mota == pytest.approx(1 - (1 + 2 + 1) / 10)
    # 3 x 0.1 (track 10) + 2 x 0.3 (track 30) + 4 x 0.2 (track 20) over 9 matched pairs
    assert r.motp == pytest.approx(1.7 / 9)
    assert (r.mostly_tracked, r.partially_tracked, r.mostly_lost) == (2, 0, 0)  # 5/5 and 4/5
    # identities: A-10 (3 frames), B-20 (4): IDTP 7 of 10 truths and 11 track reports
    assert (r.idtp, r.idfp, r.idfn) == (7, 4, 3)
    assert r.idf1 == pytest.approx(14 / 21)
    assert r.idp == pytest.approx(7 / 11) and r.idr == pytest.approx(7 / 10)


def test_velocity_class_false_tracks_and_rates_by_hand():
    r = score_tracks(swap_miss_fp_frames(), R)
    # only A has a true velocity: errors 0, 0, 0 (track 10) and 0.3, 0.3 (track 30)
    assert r.velocity_pairs == 5
    assert r.velocity_rmse == pytest.approx(math.sqrt(2 * 0.09 / 5))
    assert r.class_accuracy == pytest.approx(7 / 9)  # track 30 says walker twice
    assert (r.confirmed_tracks, r.false_tracks) == (4, 1)  # track 90
    assert r.duration_s == 60.0
    assert r.false_tracks_per_min == pytest.approx(1.0)
    assert r.switches_per_min == pytest.approx(1.0)
    assert dict(r.confirm_delays_s) == {1: 0.0, 2: 0.0}


def test_hota_perfect_is_one():
    frames = [MotFrame(k * 0.1, (O(1, k, 0.0), O(2, 0.0, 3.0)), (T(7, k, 0.0), T(8, 0.0, 3.0)))
              for k in range(3)]
    r = score_tracks(frames, R)
    assert r.hota == pytest.approx(1.0) and r.deta == pytest.approx(1.0)
    assert r.assa == pytest.approx(1.0)


def test_hota_known_values():
    # HOTA_a = sqrt(DetA_a AssA_a), DetA = TP / (TP + FN + FP), AssA = mean over TPs of
    # TPA / (TPA + FNA + FPA), averaged over a = 0.05 ... 0.95 (Luiten et al. 2021)
    half = [MotFrame(0.0, (O(1, 0, 0),), (T(5, 0, 0),)), MotFrame(0.1, (O(1, 0, 0),))]
    r = score_tracks(half, R)  # TP 1, FN 1; TPA 1, FNA 1
    assert (r.deta, r.assa, r.hota) == pytest.approx((0.5, 0.5, 0.5))

    switch = [MotFrame(0.1 * k, (O(1, 0, 0),), (T(5 if k < 2 else 6, 0, 0),)) for k in range(4)]
    r = score_tracks(switch, R)  # TP 4; every TP has TPA 2, FNA 2, FPA 0
    assert (r.deta, r.assa) == pytest.approx((1.0, 0.5))
    assert r.hota == pytest.approx(math.sqrt(0.5))

    # 0.24 m off at max_dist 0.5: similarity 0.52 matches at a = 0.05 ... 0.50 (10 of 19)
    off = [MotFrame(0.1 * k, (O(1, 0, 0),), (T(5, 0.24, 0),)) for k in range(3)]
    r = score_tracks(off, R)
    assert (r.deta, r.assa, r.hota) == pytest.approx((10 / 19, 10 / 19, 10 / 19))


def dont_care_frames() -> list[MotFrame]:
    """Labelled A tracked by 1; unlabelled D (too few returns) at (3, 0) with track 2 on it in
    frames 0 and 1, alone in frame 2."""
    a, d = O(1, 0.0, 0.0), O(9, 3.0, 0.0, dont_care=True)
    t1, t2 = T(1, 0.05, 0.0), T(2, 3.1, 0.0)
    return [MotFrame(0.0, (a, d), (t1, t2)), MotFrame(0.1, (a, d), (t1, t2)),
            MotFrame(0.2, (a, d), (t1,))]


def test_track_on_dont_care_object_changes_nothing():
    r = score_tracks(dont_care_frames(), R)
    without = score_tracks([MotFrame(f.stamp, f.objects[:1], f.tracks[:1])
                            for f in dont_care_frames()], R)
    assert r.summary() == pytest.approx(without.summary(), nan_ok=True)
    assert (r.num_objects, r.num_false_positives, r.num_misses, r.mota) == (3, 0, 0, 1.0)
    assert r.absorbed == 2 and r.false_tracks == 0
    assert r.hota == pytest.approx(without.hota)
    # dropping only the object (no don't-care handling) would make track 2 false
    naive = score_tracks([MotFrame(f.stamp, f.objects[:1], f.tracks)
                          for f in dont_care_frames()], R)
    assert (naive.num_false_positives, naive.false_tracks) == (2, 1)


def test_strict_counts_dont_care_objects():
    r = score_tracks(dont_care_frames(), R, strict=True)
    assert (r.num_objects, r.num_matches, r.num_misses, r.absorbed) == (6, 5, 1, 0)
    assert r.mota == pytest.approx(5 / 6)


def test_dont_care_never_takes_a_labelled_objects_track():
    # the only track is nearer the don't-care object, yet A can have it: A is matched
    f = MotFrame(0.0, (O(1, 0.0, 0.0), O(2, 0.3, 0.0, dont_care=True)), (T(5, 0.2, 0.0),))
    r = score_tracks([f], R)
    assert (r.num_matches, r.num_misses, r.absorbed) == (1, 0, 0)
    # two tracks near A: A keeps the one it needs, the don't-care object absorbs the other
    f = MotFrame(0.0, (O(1, 0.0, 0.0), O(2, 0.4, 0.0, dont_care=True)),
                 (T(5, 0.2, 0.0), T(6, 0.0, 0.0)))
    r = score_tracks([f], R)
    assert (r.num_matches, r.num_false_positives, r.absorbed) == (1, 0, 1)
    assert r.motp == pytest.approx(0.0)  # A got track 6, the nearer-to-A one


def test_time_to_confirm_by_hand():
    # object 1: unlabelled at t=0, labelled from t=1; its track is tentative until t=2
    # object 2: never tracked; object 3: a confirmed track from its first frame
    frames = []
    for k in range(5):
        objs = (O(1, 0.0, 0.0, dont_care=k == 0), O(2, 5.0, 5.0), O(3, -4.0, 0.0))
        frames.append(MotFrame(float(k), objs, (T(5, 0.0, 0.0, confirmed=k >= 2),
                                                T(6, -4.0, 0.0))))
    for confirmed_only in (True, False):
        r = score_tracks(frames, R, confirmed_only=confirmed_only)
        assert dict(r.confirm_delays_s) == {1: 1.0, 2: math.inf, 3: 0.0}
        assert r.time_to_confirm_median_s == 1.0
    assert dict(score_tracks(frames, R, strict=True).confirm_delays_s)[1] == 2.0
    # tentative track 5 is scored only on request: a match at t=1 instead of a miss
    assert (score_tracks(frames, R).num_misses
            - score_tracks(frames, R, confirmed_only=False).num_misses) == 1


def test_false_tracks_per_minute_by_hand():
    a, d = O(1, 0.0, 0.0), O(2, 8.0, 0.0, dont_care=True)
    frames = [MotFrame(15.0 * k, (a, d), (
        T(1, 3.0, 3.0),                      # confirmed, never near anything: false
        T(2, 0.0, 0.0) if k == 1 else T(2, -3.0, 0.0),  # matched once: not false
        T(3, -5.0, -5.0, confirmed=False),   # never confirmed: not a confirmed track
        T(4, 8.1, 0.0),                      # only ever on the don't-care object: not false
    )) for k in range(3)]
    r = score_tracks(frames, R, confirmed_only=False)
    assert (r.confirmed_tracks, r.false_tracks, r.duration_s) == (3, 1, 30.0)
    assert r.false_tracks_per_min == pytest.approx(2.0)


def test_split_segments_cuts_after_gaps_above_max():
    stamps = [0.0, 0.5, 1.5, 3.0, 3.5, 20.5]  # gaps 0.5, 1.0 (kept), 1.5, 0.5, 17
    assert split_segments(stamps) == [slice(0, 3), slice(3, 5), slice(5, 6)]
    assert split_segments(stamps, max_gap_s=2.0) == [slice(0, 5), slice(5, 6)]
    assert split_segments([]) == []


def gap_frames() -> list[MotFrame]:
    """Object 1 tracked by 1 over three frames; 10 s of dropped scans; then tracked by 2 once,
    missed once, and a false positive 9."""
    o = (O(1, 0.0, 0.0),)
    return [MotFrame(0.0, o, (T(1, 0, 0),)), MotFrame(0.5, o, (T(1, 0, 0),)),
            MotFrame(1.0, o, (T(1, 0, 0),)), MotFrame(11.0, o, (T(2, 0, 0),)),
            MotFrame(11.5, o, (T(9, 10.0, 10.0),))]


def test_pooled_segments_sum_counts():
    frames = gap_frames()
    parts = [score_tracks(frames[s], R) for s in split_segments([f.stamp for f in frames])]
    assert [p.mota for p in parts] == [1.0, 0.0]
    r = score_recording(frames, R)
    assert r.summary() == pytest.approx(pool(parts).summary(), nan_ok=True)
    assert (r.frames, r.duration_s, r.num_objects, r.num_switches) == (5, 1.5, 5, 0)
    assert r.mota == pytest.approx(1 - 2 / 5)  # not the mean 0.5 of the two
    assert r.idf1 == pytest.approx(2 * 4 / (2 * 4 + 1 + 1))  # not the mean 0.75
    # HOTA pooled by trackeval: DetA 4/6; AssA weighted by TPs (3 x 1 + 1 x 1/2) / 4
    assert r.deta == pytest.approx(4 / 6) and r.assa == pytest.approx(0.875)
    assert r.hota == pytest.approx(math.sqrt(4 / 6 * 0.875))
    # scored as one sequence, the new id after the gap is an ID switch
    whole = score_tracks(frames, R)
    assert whole.num_switches == 1 and whole.mota == pytest.approx(1 - 3 / 5)


def test_bad_input_refused():
    with pytest.raises(ValueError, match="stamp order"):
        score_tracks([MotFrame(1.0), MotFrame(0.5)], R)
    with pytest.raises(ValueError, match="duplicate track"):
        score_tracks([MotFrame(0.0, (), (T(1, 0, 0), T(1, 1, 1)))], R)


def test_empty_sequence_scores_without_crashing():
    r = score_tracks([MotFrame(0.0), MotFrame(0.1)], R)
    assert r.num_objects == 0 and math.isnan(r.mota) and r.false_tracks == 0


def test_reported_tracks_and_scenario_frames():
    def track(i, status):
        return Track(i, status, np.array([1.0, 2.0, 0.5, 0.0]), np.eye(4), {"person": 0.9,
                     "walker": 0.1}, 0.9, 3, 3, 0)
    rep = reported_tracks([track(1, TrackStatus.CONFIRMED), track(2, TrackStatus.COASTING),
                           track(-3, TrackStatus.TENTATIVE)])
    assert [t.confirmed for t in rep] == [True, True, False]
    assert (rep[0].x, rep[0].vx, rep[0].cls) == (1.0, 0.5, "person")

    sc = scenario("straight", seed=1)
    frames = scenario_frames(sc, [[] for _ in sc.stamps])
    v = np.array([(f.objects[0].vx, f.objects[0].vy) for f in frames])
    assert np.allclose(v, [0.3, 1.0])  # the path's velocity, from finite differences
    assert frames[0].objects[0].cls == sc.classes[0]


def test_mot_metrics_wrapper_on_perfect_tracks():
    sc = scenario("crossing", seed=0)
    frames = [[Track(i + 1, TrackStatus.CONFIRMED, np.r_[sc.truth[i, k], 0.0, 0.0], np.eye(4),
                     {}, 1.0, 1, 1, 0) for i in range(len(sc.truth))]
              for k in range(len(sc.stamps))]
    m = mot_metrics(sc, frames)
    assert m == {"mota": 1.0, "motp": 0.0, "num_switches": 0.0, "num_fragmentations": 0.0,
                 "idf1": 1.0}


def test_track_jumps_by_hand():
    """Frames 0.1 s apart. Track 1 moves at 1 m/s: 0.0, 0.1, 0.2, then 0.9 (0.6 m past the
    predicted 0.3): one jump. Track 2 (no velocity) steps 0.4 m (not a jump), then 0.6 m (one).
    Track 3 is tentative and jumps 2 m: counted only with confirmed_only=False. Track 4 is
    missing from frame 2 and comes back 3 m away: not consecutive, not a jump."""
    xs1, xs2 = (0.0, 0.1, 0.2, 0.9), (5.0, 5.4, 6.0, 6.0)
    frames = []
    for k in range(4):
        tr = [T(1, xs1[k], 0.0, 1.0, 0.0), T(2, xs2[k], 2.0),
              T(3, 2.0 * k, -3.0, confirmed=False)]
        if k != 2:
            tr.append(T(4, -5.0 + (3.0 if k == 3 else 0.0), 0.0))
        frames.append(MotFrame(0.1 * k, (), tuple(tr)))
    assert score_tracks(frames, R).track_jumps == 2
    assert score_tracks(frames, R, confirmed_only=False).track_jumps == 5
    r = score_tracks(frames, R)
    assert r.jumps_per_min == pytest.approx(2 / (0.3 / 60.0))
    assert pool([r, r]).track_jumps == 4 and "jumps_per_min" in r.summary()


def test_track_jumps_read_moving_frames_in_the_fixed_frame():
    """The same fixed-frame tracks given in a laser frame that drives and turns (each frame's
    pose kept): the count is the fixed frame's. Without the poses, the driving alone (1.1 m per
    frame) makes the standing track jump at every step."""
    rng = np.random.default_rng(3)
    fixed = [[(1, 0.6 * k, 1.0, 6.0, 0.0), (2, 4.0, -1.0 + (1.5 if k == 4 else 0.0), 0.0, 0.0)]
             for k in range(6)]  # track 1 at 6 m/s, 0.6 m per 0.1 s: no jump as predicted;
    # track 2 stands but for one 1.5 m step out and back
    poses = [(1.0 * k, 0.5 * k, float(rng.uniform(-math.pi, math.pi))) for k in range(6)]
    moving, still = [], []
    for k, (pose, tracks) in enumerate(zip(poses, fixed)):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx = [(x - pose[0], y - pose[1]) for _, x, y, _, _ in tracks]
        tr = tuple(T(i, c * ex + s * ey, -s * ex + c * ey, c * vx + s * vy, -s * vx + c * vy)
                   for (i, _, _, vx, vy), (ex, ey) in zip(tracks, dx))
        moving.append(MotFrame(0.1 * k, (), tr, pose))
        still.append(MotFrame(0.1 * k, (), tuple(T(i, x, y, vx, vy)
                                                 for i, x, y, vx, vy in tracks)))
    assert score_tracks(still, R).track_jumps == 2  # into and out of the 1.5 m step
    assert score_tracks(moving, R).track_jumps == 2
    # without the velocity track 1's every 0.6 m step would be a jump
    slow = [MotFrame(f.stamp, f.objects, tuple(T(t.id, t.x, t.y) for t in f.tracks))
            for f in still]
    assert score_tracks(slow, R).track_jumps == 2 + 5
    blind = [MotFrame(f.stamp, f.objects, f.tracks) for f in moving]
    assert score_tracks(blind, R).track_jumps >= 5

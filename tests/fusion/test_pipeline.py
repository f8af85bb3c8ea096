"""fusion.Pipeline: detector and tracker as one, in odom, over two lasers and odometry."""

import logging
import math

import numpy as np
import pytest

from drow_detect.detector import Detector
from fusion.config import FusionConfig, LaserConfig, OdometryConfig
from fusion.pipeline import Pipeline
from drow_track.clock import BACK_JUMP_AFTER
from fusion.settled import RELEARN_AFTER
from tests.fusion.scene import BACK, FRONT, laser_scan, person, person_behind, robot_pose

PEOPLE = (person, person_behind)
PERIOD = 1 / 12.5


@pytest.fixture(scope="module")
def detector():
    return Detector.load(None)  # the shipped model: these are real detections


def _config(front=FRONT, back=BACK, **kw):
    return FusionConfig(lasers=(LaserConfig(topic="/front", mount=front),
                                LaserConfig(topic="/back", mount=back)), **kw)


def _run(pipe, seconds=4.0, odom_every=0.02, lasers=(("/front", FRONT, "front"),
                                                      ("/back", BACK, "back")),
         odom=robot_pose, offset_back=0.037):
    """Feed odometry at 50 Hz and both lasers at 12.5 Hz (the back one offset in time) in stamp
    order, as a log would hold them; returns every StepResult."""
    events = [(k * odom_every, "odom", None) for k in range(int(seconds / odom_every) + 1)]
    for j, (topic, mount, frame) in enumerate(lasers):
        events += [(k * PERIOD + j * offset_back, topic, (mount, frame, k))
                   for k in range(int(seconds / PERIOD))]
    out = []
    for t, what, info in sorted(events, key=lambda e: e[0]):
        if what == "odom":
            out += pipe.odometry(t, odom(t))
        else:
            mount, frame, k = info
            out += pipe.scan(what, laser_scan(t, mount, frame, k, PEOPLE))
    return out + pipe.flush()


def _errors(results):
    """Per person, the distance of the nearest confirmed track to the truth after 2 s."""
    late = [r for r in results if r.scan.stamp > 2.0]
    assert late
    errs = {0: [], 1: []}
    for r in late:
        for i, p in enumerate(PEOPLE):
            truth = np.array(p(r.scan.stamp))
            d = [np.hypot(*(t.position - truth)) for t in r.tracks]
            errs[i].append(min(d) if d else np.inf)
    return {i: float(np.median(e)) for i, e in errs.items()}


def test_two_lasers_on_a_moving_robot_give_tracks_in_odom_at_the_truth(detector):
    pipe = Pipeline(_config(), detector=detector)
    results = _run(pipe)
    assert pipe.counters["tracked"] == pipe.counters["scans"] == len(results)
    assert [r.scan.stamp for r in results] == sorted(r.scan.stamp for r in results)
    assert {r.topic for r in results} == {"/front", "/back"}
    errs = _errors(results)
    assert errs[0] < 0.25 and errs[1] < 0.25, errs
    # each person is seen by one laser only, and both end up confirmed in one track set
    last = results[-1].tracks
    assert len({t.id for t in last}) == len(last) >= 2
    moving = [t for t in last if np.hypot(*t.velocity) > 0.3]
    assert moving, "the walking people's tracks have their velocity"


def test_a_swapped_mount_puts_the_people_elsewhere(detector):
    """The test above would fail with the lasers' mounts swapped: this is that run."""
    pipe = Pipeline(_config(front=BACK, back=FRONT), detector=detector)
    errs = _errors(_run(pipe))
    assert errs[0] > 1.0 and errs[1] > 1.0, errs


def test_a_scan_in_another_frame_than_its_lasers_is_dropped(detector, caplog):
    pipe = Pipeline(_config(), detector=detector)
    pipe.odometry(0.0, robot_pose(0.0))
    pipe.odometry(0.5, robot_pose(0.5))
    pipe.scan("/front", laser_scan(0.1, FRONT, "front", 0))
    with caplog.at_level(logging.WARNING):
        pipe.scan("/front", laser_scan(0.2, BACK, "back", 1))  # the back laser's frame
        pipe.flush()
    assert pipe.counters["frame_changed"] == 1 and "frame 'back'" in caplog.text
    assert pipe.counters["tracked"] == 1


def test_missing_mount_missing_odometry_late_and_repeated_scans_are_counted(detector):
    pipe = Pipeline(FusionConfig(lasers=(LaserConfig(topic="/front", mount=FRONT),),
                                 reorder_window_s=0.0), detector=detector)
    for k in range(6):
        pipe.odometry(0.1 * k, robot_pose(0.1 * k))
    pipe.scan("/front", laser_scan(0.2, FRONT, "front", 0))
    pipe.scan("/front", laser_scan(0.2, FRONT, "front", 1))     # the same stamp again
    pipe.scan("/front", laser_scan(0.1, FRONT, "front", 2))     # older than what was tracked
    pipe.scan("/side", laser_scan(0.3, FRONT, "side", 0))       # a laser with no mount
    pipe.scan("/front", laser_scan(3.0, FRONT, "front", 3))     # odometry stopped at 0.5 s
    pipe.flush()
    c = pipe.counters
    assert (c["tracked"], c["repeated"], c["late"], c["no_mount"], c["no_odometry"]) == \
        (1, 1, 1, 1, 1)


def test_an_odometry_jump_resets_the_tracks(detector, caplog):
    pipe = Pipeline(_config(), detector=detector)
    _run(pipe, seconds=2.0)
    assert pipe.tracks
    with caplog.at_level(logging.WARNING):
        pipe.odometry(2.1, (50.0, 0.0, 0.0))
    assert pipe.counters["odometry_jumps"] == 1 and "moves" in caplog.text
    assert pipe.tracks == [] and pipe.counters["resets"] == 1


def test_interleaved_lasers_reach_the_tracker_in_stamp_order(detector):
    """Scans given out of order within the reorder window are processed in stamp order."""
    pipe = Pipeline(_config(reorder_window_s=0.2, odometry=OdometryConfig(source="stationary")),
                    detector=detector)
    stamps = [0.00, 0.08, 0.04, 0.16, 0.12, 0.24, 0.20, 0.32, 0.28]
    out = []
    for k, t in enumerate(stamps):
        topic, mount, frame = (("/front", FRONT, "front") if k % 2 == 0 else
                               ("/back", BACK, "back"))
        out += pipe.scan(topic, laser_scan(t, mount, frame, k))
    out += pipe.flush()
    assert [r.scan.stamp for r in out] == sorted(stamps)
    assert pipe.counters["late"] == 0


def test_stationary_mode_needs_no_odometry(detector):
    pipe = Pipeline(FusionConfig(lasers=(LaserConfig(topic="/front", mount=(0.0, 0.0, 0.0)),),
                                 odometry=OdometryConfig(source="stationary")),
                    detector=detector)
    out = []
    for k in range(30):
        t = k * PERIOD
        scan = laser_scan(t, (0.0, 0.0, 0.0), "front", k, (person,), base=lambda t: (0, 0, 0))
        out += pipe.scan("/front", scan)
    out += pipe.flush()
    assert len(out) == 30 and pipe.counters["no_odometry"] == 0
    truth = np.array(person(out[-1].scan.stamp))
    # the robot stands at the odom origin: the laser frame is odom
    assert min(np.hypot(*(t.position - truth)) for t in out[-1].tracks) < 0.25


def test_a_nan_odometry_message_is_counted_not_fatal(detector):
    pipe = Pipeline(_config(), detector=detector)
    assert pipe.odometry(0.0, (float("nan"), 0.0, 0.0)) == []
    assert pipe.counters["odometry_refused"] == 1
    _run(pipe, seconds=1.0)
    assert pipe.counters["tracked"] > 0


def test_a_radius_for_every_tracked_class_is_needed(detector):
    with pytest.raises(ValueError, match=r"object_radius_m lacks .*'walker'"):
        Pipeline(_config(object_radius_m={"person": 0.3, "wheelchair": 0.6}), detector=detector)


def test_one_laser_never_waits_and_two_wait_only_for_each_other(detector):
    """The reorder window is a bound: a scan goes on as soon as no earlier one can come."""
    cfg = FusionConfig(lasers=(LaserConfig(topic="/front", mount=FRONT),),
                       odometry=OdometryConfig(source="stationary"), reorder_window_s=0.5)
    one = Pipeline(cfg, detector=detector)
    for k in range(3):  # processed by the call that gives it: no latency from the window
        (res,) = one.scan("/front", laser_scan(k * PERIOD, FRONT, "front", k))
        assert res.scan.seq == k
    two = Pipeline(_config(reorder_window_s=0.5, odometry=OdometryConfig(source="stationary")),
                   detector=detector)
    assert two.scan("/front", laser_scan(0.00, FRONT, "front", 0)) == []  # /back unheard: waits
    (r0,) = two.scan("/back", laser_scan(0.04, BACK, "back", 1))  # /back past 0.00: it goes on
    assert r0.scan.stamp == 0.00
    (r1,) = two.scan("/front", laser_scan(0.08, FRONT, "front", 2))  # /front past 0.04
    assert r1.scan.stamp == 0.04
    assert [r.scan.stamp for r in two.flush()] == [0.08]


def test_steadily_interleaved_lasers_stop_waiting_once_their_periods_are_known(detector):
    """Two lasers at 12.7 Hz, 39 ms apart (the MiR): once each has given a few scans, a scan is
    processed by the call that gives it, since the other laser's next scan is due after it."""
    two = Pipeline(_config(reorder_window_s=0.5, odometry=OdometryConfig(source="stationary")),
                   detector=detector)
    period, offset = 0.0788, 0.0394
    rng = np.random.default_rng(0)
    at_once, n = [], 0
    for k in range(20):
        for topic, mount, frame, t0 in (("/front", FRONT, "front", 0.0),
                                        ("/back", BACK, "back", offset)):
            t = 1.0 + t0 + k * period + rng.normal(0, 0.002)  # the simulator's stamp jitter
            got = two.scan(topic, laser_scan(t, mount, frame, n))
            n += 1
            at_once.append([r.scan.stamp for r in got] == [t])
    rest = two.flush()
    assert all(at_once[6:]) and not all(at_once[:3])  # waits only while periods are unknown
    assert rest == [] and two.counters["late"] == 0 and two.counters["tracked"] == 40


def test_a_laser_that_comes_early_after_all_is_dropped_as_late_not_reordered(detector):
    two = Pipeline(_config(reorder_window_s=0.5, odometry=OdometryConfig(source="stationary")),
                   detector=detector)
    for k in range(4):
        two.scan("/back", laser_scan(0.04 + 0.08 * k, BACK, "back", 2 * k))
        two.scan("/front", laser_scan(0.08 * k + 0.08, FRONT, "front", 2 * k + 1))
    # /back's last was 0.28 and its next is due about 0.36: a /front scan at 0.33 goes on...
    (r,) = two.scan("/front", laser_scan(0.33, FRONT, "front", 9))
    assert r.scan.stamp == 0.33
    # ... and a /back scan stamped 0.30 (three quarters of a period early) comes too late
    assert two.scan("/back", laser_scan(0.30, BACK, "back", 10)) == []
    assert two.counters["late"] == 1


def test_a_laser_whose_geometry_changes_is_refused_by_name(detector, caplog):
    pipe = Pipeline(_config(odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0),
                    detector=detector)
    first = laser_scan(0.1, FRONT, "front", 0)
    assert len(pipe.scan("/front", first)) == 1
    fewer = first.replace(ranges=first.ranges[:400], stamp=0.2)
    turned = first.replace(angle_min=first.angle_min + 0.1, stamp=0.3)
    with caplog.at_level(logging.WARNING):
        assert pipe.scan("/front", fewer) == [] and pipe.scan("/front", turned) == []
    assert pipe.counters["beam_count_changed"] == 1 and pipe.counters["geometry_changed"] == 1
    assert "400 beams" in caplog.text and "scans have 450" in caplog.text
    assert len(pipe.scan("/front", first.replace(stamp=0.4))) == 1  # its own geometry goes on


def test_a_laser_whose_first_scan_was_the_odd_one_keeps_its_later_scans(detector, caplog):
    """One short first scan made every later, good, scan `beam_count_changed`: the laser's
    geometry is relearnt from RELEARN_AFTER scans in a row that agree, and the rest are tracked."""
    pipe = Pipeline(_config(odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0),
                    detector=detector)
    good = [laser_scan(0.1 * (k + 1), FRONT, "front", k) for k in range(RELEARN_AFTER + 5)]
    pipe.scan("/front", good[0].replace(ranges=good[0].ranges[:440], stamp=0.05))
    with caplog.at_level(logging.WARNING):
        results = [pipe.scan("/front", s) for s in good]
    assert pipe.counters["beam_count_changed"] == RELEARN_AFTER - 1
    assert pipe.counters["geometry_relearned"] == 1 and "taken as its geometry" in caplog.text
    assert [len(r) for r in results] == [0] * (RELEARN_AFTER - 1) + [1] * 6
    assert pipe.counters["tracked"] == 1 + 6  # the odd first scan, the relearning one, 5 after
    # and a laser's frame the same way
    pipe = Pipeline(_config(odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0),
                    detector=detector)
    pipe.scan("/front", good[0].replace(frame_id="typo", stamp=0.05))
    results = [pipe.scan("/front", s) for s in good]
    assert pipe.counters["frame_changed"] == RELEARN_AFTER - 1
    assert pipe.counters["frame_relearned"] == 1 and results[-1]


def test_an_adopted_geometry_takes_effect_at_its_scan_not_before(detector):
    """drow-node relearnt a laser and has the pipeline adopt the new beams with the scan that
    relearnt them: that laser's older scans, still in the reorder buffer, keep the old rule."""
    two = Pipeline(_config(reorder_window_s=10.0, odometry=OdometryConfig(source="stationary")),
                   detector=detector)
    done = two.scan("/back", laser_scan(0.0, BACK, "back", 0))
    old = laser_scan(0.04, FRONT, "front", 1)
    done += two.scan("/front", old)
    assert [r.topic for r in done] in ([], ["/back"])  # /back may deliver one before 0.04
    new = old.replace(ranges=old.ranges[:440], stamp=0.12)
    two.adopt_laser("/front", new)
    done += two.scan("/front", new)
    done += two.flush()
    assert [(r.topic, r.scan.stamp) for r in done if r.topic == "/front"] == [("/front", 0.04),
                                                                             ("/front", 0.12)]
    assert two.counters["beam_count_changed"] == 0 and two.counters["tracked"] == 3
    later = two.scan("/front", old.replace(stamp=0.2))  # the old beams are now refused
    assert later == [] and two.flush() == [] and two.counters["beam_count_changed"] == 1


def test_a_lasers_first_scan_warms_every_batch_shape_it_can_give():
    """The pipeline warms the detector's kernels for every padded window count up to the laser's
    beam count at its first scan, so later scans with other valid-beam counts compile nothing."""
    from drow_detect.detector import WINDOW_BUCKET

    det = Detector.load(None)
    pipe = Pipeline(FusionConfig(lasers=(LaserConfig(topic="/front", mount=(0.0, 0.0, 0.0)),),
                                 odometry=OdometryConfig(source="stationary")), detector=det)
    scan = laser_scan(0.0, (0.0, 0.0, 0.0), "front", 0, (person,), base=lambda t: (0, 0, 0))
    assert det._warm == set()
    pipe.scan("/front", scan)
    top = -(-scan.n_beams // WINDOW_BUCKET) * WINDOW_BUCKET
    assert det._warm == set(range(WINDOW_BUCKET, top + 1, WINDOW_BUCKET))


def test_one_scan_stamped_far_ahead_costs_that_scan_alone(detector):
    """A bogus stamp 1e6 s ahead used to set the tracker's time, so that every later scan was
    `late` until BACK_JUMP_AFTER of them restarted the pipeline: now the laser's next scan shows
    the stamp was wrong, and only that scan is dropped (`stamp_ahead`), the tracks kept."""
    pipe = Pipeline(_config(odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0),
                    detector=detector)
    n, ids = 40, []
    for k in range(n):
        scan = laser_scan(0.1 * (k + 1), FRONT, "front", k)
        for r in pipe.scan("/front", scan.replace(stamp=scan.stamp + 1e6) if k == 5 else scan):
            ids.append({t.id for t in r.tracks})
    pipe.flush()
    c = pipe.counters
    assert c["stamp_ahead"] == 1 and c["late"] == 0 and c["clock_went_back"] == 0
    assert c["resets"] == 0 and c["tracked"] == n - 1
    assert pipe.tracker.stamp == pytest.approx(0.1 * n)
    assert ids[4] and ids[4] <= ids[5] and ids[5] <= ids[-1]  # the tracks go on through it


def _live(pipe, n, clock=lambda t: t, bogus=None, odom_lag=0.03):
    """One laser at 10 Hz with odometry at 50 Hz that arrives `odom_lag` after the scan it
    brackets (live, as a ROS node gets them), both stamped `clock(t)`; scan number `bogus` is
    stamped 1e6 s ahead. Returns the stamps processed, in order."""
    done, sent = [], 0.0
    for k in range(n):
        t = 0.1 * (k + 1)
        stamp = clock(t) + (1e6 if k == bogus else 0.0)
        done += [r.scan.stamp for r in pipe.scan("/front", laser_scan(t, FRONT, "front", k)
                                                 .replace(stamp=stamp))]
        while sent <= t + odom_lag:  # odometry up to just past this scan
            done += [r.scan.stamp for r in pipe.odometry(clock(sent), robot_pose(sent))]
            sent = round(sent + 0.02, 9)
    return done + [r.scan.stamp for r in pipe.flush()]


def test_with_odometry_after_its_scans_a_far_ahead_stamp_does_not_stop_the_waiting(detector):
    """Live, each scan waits in the reorder buffer for the odometry past it. A scan stamped
    1e6 s ahead made the buffer's time 1e6 s, so no scan waited and every later one was dropped
    as `no_odometry`: now it is dropped alone, and the others are all tracked in order."""
    pipe = Pipeline(_config(), detector=detector)
    n = 30
    done = _live(pipe, n, bogus=10)
    c = pipe.counters
    assert c["stamp_ahead"] == 1 and c["no_odometry"] == 0 and c["late"] == 0
    assert c["tracked"] == n - 1 and done == sorted(done) and len(done) == n - 1


def test_a_gap_in_the_data_is_tracked_across_with_one_scan_of_latency(detector, caplog):
    """Scans and odometry both stop for 5 s and go on: nothing is dropped; the first scan
    after the gap comes out with the next one (one period later)."""
    pipe = Pipeline(_config(), detector=detector)
    n = 30
    with caplog.at_level(logging.WARNING):
        done = _live(pipe, n, clock=lambda t: t + 5.0 if t > 1.55 else t)
    assert pipe.counters["stamp_ahead"] == 0 and "stamp_ahead" not in caplog.text
    assert pipe.counters["tracked"] == n and len(done) == n and done == sorted(done)
    assert pipe.counters["no_odometry"] == 0


def test_a_clock_that_went_back_is_followed_with_odometry_too(detector):
    """Every stamp 100 s earlier from 3 s on (a restarted clock, odometry with it): after
    BACK_JUMP_AFTER late scans the pipeline starts again, odometry included, and tracks the
    rest; ids go on counting (a planner never sees one id on two objects)."""
    pipe = Pipeline(_config(reorder_window_s=0.0), detector=detector)
    ids_before, ids_after = set(), set()
    t, n_after = 0.0, 0
    for k in range(80):
        t = 0.1 * (k + 1)
        shift = -100.0 if t > 3.0 else 0.0
        for j in range(5):  # odometry at 50 Hz, ahead of the scan
            s = t - 0.1 + 0.02 * (j + 1)
            pipe.odometry(s + shift, robot_pose(s))
        for r in pipe.scan("/front", laser_scan(t, FRONT, "front", k).replace(stamp=t + shift)):
            (ids_after if shift else ids_before).update(tr.id for tr in r.tracks)
            n_after += bool(shift)
    assert pipe.counters["clock_went_back"] == 1 and pipe.counters["late"] == BACK_JUMP_AFTER - 1
    # the scans after the restart are tracked, but the first: the new line's odometry so far
    # was refused while the old line's time stood
    assert pipe.counters["odometry_refused"] > 0 and pipe.counters["no_odometry"] == 1
    assert n_after == 50 - BACK_JUMP_AFTER
    assert ids_before and ids_after and not ids_before & ids_after

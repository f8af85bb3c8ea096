"""Laser odometry (`odometry.source: scan_match`): a NumPy ray-cast room against the true path."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from drow_detect.poses import compose, relative
from fusion.config import ScanMatchConfig
from fusion.scan_odometry import ScanOdometry
from tests.fusion.room import cast, robot_path

MOUNT = (0.3, -0.1, math.radians(10.0))
LEIGH = (math.radians(-135.0), math.radians(0.352), 768)  # the Leigh robots' 270 deg lasers
MIR_FRONT = (math.radians(135.0), math.radians(-0.5), 541)  # a negative increment


def _error(a, b):
    """(metres, degrees) between two poses."""
    d = relative(a, b)
    return math.hypot(d[0], d[1]), abs(math.degrees(math.remainder(d[2], 2 * math.pi)))


@pytest.mark.parametrize("geom", [LEIGH, MIR_FRONT], ids=["leigh", "negative_increment"])
def test_a_loop_through_the_room_follows_the_true_path_within_centimetres(geom):
    rng = np.random.default_rng(1)
    odo = ScanOdometry(MOUNT, start=robot_path(0.0))
    errors, n = [], 120  # 12 s at 10 Hz: 3.6 m and 1.8 rad of driving
    for k in range(n):
        t = 0.1 * k
        step = odo.update(cast(compose(robot_path(t), MOUNT), geom, rng, t, "laser"))
        assert step.pose is not None, step.why
        errors.append(_error(robot_path(t), step.pose))
    metres, degrees = np.array(errors).T
    assert metres.max() < 0.05 and degrees.max() < 0.5, (metres.max(), degrees.max())
    assert 5 < odo.counters["scan_match_keyframes"] < n / 3  # it re-keys as it drives, not per scan
    assert odo.counters["scan_match_matched"] == n - 1


def test_a_standing_robot_keeps_its_first_keyframe_and_does_not_drift():
    rng = np.random.default_rng(2)
    start = (0.5, -0.4, 0.7)
    odo = ScanOdometry(MOUNT, start=start)
    for k in range(60):
        step = odo.update(cast(compose(start, MOUNT), LEIGH, rng, 0.1 * k, "laser", noise=0.02))
        metres, degrees = _error(start, step.pose)
        assert metres < 0.01 and degrees < 0.1
    assert odo.counters["scan_match_keyframes"] == 1


def test_a_featureless_corridor_is_refused_never_guessed_and_restarts():
    """Two long parallel walls fix nothing along them: every match after the first scan is
    refused, and after `restart_after` refusals in a row the odometry starts over there."""
    corridor = np.array([(-60, -1.2, 60, -1.2), (-60, 1.3, 60, 1.3)], dtype=np.float64)
    rng = np.random.default_rng(0)
    odo = ScanOdometry(MOUNT, ScanMatchConfig(restart_after=3))
    steps = [odo.update(cast(compose((0.3 * 0.1 * k, 0.0, 0.0), MOUNT), LEIGH, rng, 0.1 * k,
                             "laser", segments=corridor)) for k in range(5)]
    assert steps[0].pose is not None
    assert [s.pose is None for s in steps[1:]] == [True, True, False, True]
    assert "one direction only" in steps[1].why and "stamp 0.100000" in steps[1].why
    assert steps[3].restarted and "3 refused in a row" in steps[3].why
    assert steps[3].pose == pytest.approx(steps[0].pose)  # the last pose it knew
    assert odo.counters["scan_match_degenerate"] == 4 and odo.counters["scan_match_restarts"] == 1


def test_a_scan_with_too_few_returns_gives_no_pose_and_says_why():
    rng = np.random.default_rng(3)
    odo = ScanOdometry(MOUNT)
    first = cast(compose(robot_path(0.0), MOUNT), LEIGH, rng, 0.0, "laser")
    assert odo.update(first).pose == pytest.approx((0.0, 0.0, 0.0))  # odom starts at the base
    blind = first.replace(ranges=np.full(first.n_beams, np.nan), stamp=0.1)
    step = odo.update(blind)
    assert step.pose is None and "0 returns in [0.1, 15] m (need 40)" in step.why
    assert odo.update(first.replace(stamp=-0.05)).pose is None  # older than the last match
    assert odo.counters["scan_match_out_of_order"] == 1


def test_the_base_follows_the_current_mount():
    """The laser's motion is what is matched; a mount given anew moves the base it implies."""
    rng = np.random.default_rng(5)
    start = (0.5, -0.4, 0.7)
    odo = ScanOdometry(MOUNT, start=start)
    scan = cast(compose(start, MOUNT), LEIGH, rng, 0.0, "laser")
    odo.update(scan)
    other = (0.1, 0.2, -0.3)
    step = odo.update(scan.replace(stamp=0.1), mount=other)
    metres, degrees = _error(compose(compose(start, MOUNT), relative(other, (0, 0, 0))),
                             step.pose)
    assert metres < 0.01 and degrees < 0.1


def test_config_refuses_an_empty_range_window_bad_gates_and_an_unknown_laser():
    from fusion.config import FusionConfig, LaserConfig, OdometryConfig

    with pytest.raises(ValidationError, match="min_range_m"):
        ScanMatchConfig(min_range_m=5.0, max_range_m=5.0)
    for gates in ((), (0.1, 0.3), (0.3, -0.1)):
        with pytest.raises(ValidationError, match="gates_m"):
            ScanMatchConfig(gates_m=gates)
    odometry = OdometryConfig(source="scan_match", scan_match=ScanMatchConfig(topic="/nope"))
    with pytest.raises(ValidationError, match="'/nope' is not one of the lasers"):
        FusionConfig(lasers=(LaserConfig(topic="/scan"),), odometry=odometry)


def _pipeline(restart_after: int = 5):
    from fusion.config import FusionConfig, LaserConfig, OdometryConfig
    from fusion.pipeline import Pipeline

    sm = ScanMatchConfig(restart_after=restart_after)
    return Pipeline(FusionConfig(lasers=(LaserConfig(topic="/scan", mount=MOUNT),),
                                 odometry=OdometryConfig(source="scan_match", scan_match=sm)))


def test_the_pipeline_drops_a_refused_scan_and_restarts_after_repeated_refusals():
    """Two blind scans are refused and dropped (counted by reason); then the robot is carried
    1.4 m away (nothing matches from the prediction): after 3 refusals the odometry restarts
    there, the scans held before it go out first, the tracks are reset, and the motion after
    it is right again."""
    pipe = _pipeline(restart_after=3)
    rng = np.random.default_rng(6)
    shift = (1.0, -1.0, 0.3)

    def path(t):  # the true base: the loop, carried away from t = 2.45 s
        return compose(shift, robot_path(t)) if t > 2.45 else robot_path(t)

    blind = {12, 13}
    processed = []
    for k in range(40):
        t = 0.1 * k
        scan = cast(compose(path(t), MOUNT), LEIGH, rng, t, "laser")
        if k in blind:
            scan = scan.replace(ranges=np.full(scan.n_beams, np.nan))
        processed += [r.scan.stamp for r in pipe.scan("/scan", scan)]
    processed += [r.scan.stamp for r in pipe.flush()]
    c = pipe.counters
    assert c["scan_match_too_few_returns"] == 2 and c["scan_match_few_inliers"] == 2
    assert c["scan_match_restarts"] == 1 and c["resets"] == 1
    assert c["scan_match_refused"] == 4 and c["tracked"] == 36  # the refused ones dropped
    assert not {round(x, 6) for x in processed} & {1.2, 1.3, 2.5, 2.6}
    restart = pipe.odom.pose_at(2.7)[0]  # the odometry starts over at the 3rd carried scan
    end = pipe.odom.pose_at(3.9)[0]
    metres, degrees = _error(relative(path(2.7), path(3.9)), relative(restart, end))
    assert metres < 0.03 and degrees < 0.3


def test_a_second_laser_interpolates_across_a_refusal_and_keeps_what_comes_after_a_restart():
    """A back laser 50 ms after each matched scan. Around one blind matched scan its scans are
    placed with poses interpolated across it; those taken while the robot was carried off (before
    the restart) get no pose; one stamped after the restart scan but arriving before it is kept
    and tracked with the restarted odometry."""
    from fusion.config import FusionConfig, LaserConfig, OdometryConfig
    from fusion.pipeline import Pipeline

    back = (-0.2, 0.0, math.pi)
    sm = ScanMatchConfig(restart_after=3)
    pipe = Pipeline(FusionConfig(lasers=(LaserConfig(topic="/scan", mount=MOUNT),
                                         LaserConfig(topic="/back", mount=back)),
                                 odometry=OdometryConfig(source="scan_match", scan_match=sm)))
    rng = np.random.default_rng(8)
    shift = (1.0, -1.0, 0.3)

    def path(t):
        return compose(shift, robot_path(t)) if t > 2.45 else robot_path(t)

    def scan_of(topic, mount, t):
        return topic, cast(compose(path(t), mount), LEIGH, rng, t, topic)

    order = []
    for k in range(35):
        t = 0.1 * k
        if k == 27:  # /back's 2.75 s scan arrives before /scan's 2.7 s one
            order += [scan_of("/back", back, t + 0.05), scan_of("/scan", MOUNT, t)]
        else:
            order += [scan_of("/scan", MOUNT, t), scan_of("/back", back, t + 0.05)]
    placed = {}
    for topic, scan in order:
        if topic == "/scan" and abs(scan.stamp - 1.2) < 1e-9:
            scan = scan.replace(ranges=np.full(scan.n_beams, np.nan))
        for r in pipe.scan(topic, scan):
            placed[(r.topic, round(r.scan.stamp, 2))] = r.laser_pose
    for r in pipe.flush():
        placed[(r.topic, round(r.scan.stamp, 2))] = r.laser_pose
    for t in (1.15, 1.25):  # either side of the refused 1.2 s scan; odom = the first base
        truth = relative(path(0.0), compose(path(t), back))
        assert _error(truth, placed[("/back", t)])[0] < 0.03
    assert ("/scan", 1.2) not in placed and pipe.counters["scan_match_restarts"] == 1
    assert ("/back", 2.55) not in placed and ("/back", 2.65) not in placed
    restart = placed[("/scan", 2.7)]  # the restarted odom: the base there is where it was
    moved = relative(restart, placed[("/back", 2.75)])
    metres, degrees = _error(relative(compose(path(2.7), MOUNT), compose(path(2.75), back)), moved)
    assert metres < 0.03 and degrees < 0.3


def test_an_old_or_repeated_scan_is_refused_but_never_restarts():
    rng = np.random.default_rng(9)
    odo = ScanOdometry(MOUNT, ScanMatchConfig(restart_after=2))
    scan = cast(compose(robot_path(0.0), MOUNT), LEIGH, rng, 0.0, "laser")
    odo.update(scan)
    steps = [odo.update(scan) for _ in range(4)]
    assert all(s.pose is None and s.kind == "scan_match_out_of_order" for s in steps)
    assert not any(s.restarted for s in steps) and odo.counters["scan_match_restarts"] == 0


def test_the_pipeline_takes_its_odometry_from_the_first_lasers_scans():
    """`odometry.source: scan_match` inside `fusion.Pipeline` (drow-run and drow-node alike):
    scans alone, no odometry message, and every scan is tracked with the base where it was."""
    pipe = _pipeline()
    rng = np.random.default_rng(4)
    start = robot_path(0.0)
    for k in range(30):
        t = 0.1 * k
        pipe.scan("/scan", cast(compose(robot_path(t), MOUNT), LEIGH, rng, t, "laser"))
    pipe.flush()
    assert pipe.counters["tracked"] == 30 and pipe.counters["no_odometry"] == 0
    base, why = pipe.odom.pose_at(2.9)
    metres, degrees = _error(relative(start, robot_path(2.9)), base)  # odom = the first base
    assert metres < 0.03 and degrees < 0.3, why


def test_plan_log_names_what_scan_matching_lacks(tmp_path):
    """drow-run's plan: with two lasers and none chosen it asks for the choice; a chosen laser
    without a mount (none in the log or the config) is refused by name."""
    from drow_detect.data.mcap_io import McapLog, McapLogWriter
    from fusion.config import FusionConfig, LaserConfig, OdometryConfig
    from fusion.replay import plan_log

    rng = np.random.default_rng(7)
    path = tmp_path / "two.mcap"
    with McapLogWriter(path) as w:
        for k in range(3):
            w.write_scan("/front", cast(MOUNT, LEIGH, rng, 0.1 * k, "front"))
            w.write_scan("/back", cast(MOUNT, LEIGH, rng, 0.1 * k + 0.05, "back"))
    log = McapLog(path)
    with pytest.raises(ValueError, match="set odometry.scan_match.topic"):
        plan_log(log, FusionConfig(odometry=OdometryConfig(source="scan_match")))
    chosen = OdometryConfig(source="scan_match", scan_match=ScanMatchConfig(topic="/back"))
    with pytest.raises(ValueError, match="the scan-matching laser /back has no mount"):
        plan_log(log, FusionConfig(odometry=chosen))
    mounted = FusionConfig(lasers=(LaserConfig(topic="/front", mount=MOUNT),
                                   LaserConfig(topic="/back", mount=(0.0, 0.0, math.pi))),
                           odometry=chosen)
    plan = plan_log(log, mounted)
    assert (plan.odometry, plan.odometry_topic) == ("scan_match", "/back")

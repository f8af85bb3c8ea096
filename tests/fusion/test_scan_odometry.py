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


def test_config_refuses_an_empty_range_window_and_bad_gates():
    with pytest.raises(ValidationError, match="min_range_m"):
        ScanMatchConfig(min_range_m=5.0, max_range_m=5.0)
    with pytest.raises(ValidationError, match="gates_m"):
        ScanMatchConfig(gates_m=())


def test_the_pipeline_takes_its_odometry_from_the_first_lasers_scans():
    """`odometry.source: scan_match` inside `fusion.Pipeline` (drow-run and drow-node alike):
    scans alone, no odometry message, and every scan is tracked with the base where it was."""
    from fusion.config import FusionConfig, LaserConfig, OdometryConfig
    from fusion.pipeline import Pipeline

    cfg = FusionConfig(lasers=(LaserConfig(topic="/scan", mount=MOUNT),),
                       odometry=OdometryConfig(source="scan_match"))
    pipe = Pipeline(cfg)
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

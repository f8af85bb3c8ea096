"""fusion.Pipeline geometry: self-masks (per-laser beam intervals, the robot's footprint) and
de-skewing a moving robot's scans with LaserScan.time_increment."""

import math

import numpy as np
import pytest

from drow_detect.detector import Detector
from drow_detect.scan import Scan
from fusion.config import FusionConfig, LaserConfig, OdometryConfig
from fusion.pipeline import Pipeline
from tests.fusion.scene import N_BEAMS, laser_scan, legs

MOUNT = (0.3, 0.0, 0.0)


@pytest.fixture(scope="module")
def detector():
    return Detector.load(None)


def _stationary(detector, **laser):
    cfg = FusionConfig(lasers=(LaserConfig(topic="/l", mount=MOUNT, **laser),),
                       odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0)
    return cfg, detector


def _wall_scan(r: float = 2.0, stamp: float = 0.0) -> Scan:
    return Scan(np.full(N_BEAMS, r), -math.radians(112.5), math.radians(225.0) / (N_BEAMS - 1),
                0.05, 29.0, stamp=stamp, frame_id="front")


def test_mask_deg_reads_the_robots_own_beams_as_no_return(detector):
    cfg, det = _stationary(detector, mask_deg=((40.0, 50.0), (-112.5, -100.0)))
    pipe = Pipeline(cfg, detector=det)
    scan = _wall_scan()
    (res,) = pipe.scan("/l", scan)
    deg = np.degrees(scan.angles)
    want = ((deg >= 40) & (deg <= 50)) | (deg <= -100)
    np.testing.assert_array_equal(~res.scan.valid, want)
    assert pipe.counters["self_masked_returns"] == want.sum() > 0


def test_mask_deg_intervals_hold_in_any_angle_convention(detector):
    # a laser whose beams run 0 .. 360 deg: the interval [-10, 10] covers 350 .. 360 and 0 .. 10
    cfg, det = _stationary(detector, mask_deg=((-10.0, 10.0),))
    pipe = Pipeline(cfg, detector=det)
    scan = Scan(np.full(720, 3.0), 0.0, math.radians(0.5), 0.05, 29.0, frame_id="front")
    (res,) = pipe.scan("/l", scan)
    deg = np.degrees(scan.angles)
    np.testing.assert_array_equal(~res.scan.valid, (deg <= 10 + 1e-9) | (deg >= 350 - 1e-9))


def test_footprint_masks_returns_inside_the_robot_only(detector):
    cfg = FusionConfig(lasers=(LaserConfig(topic="/l", mount=MOUNT),),
                       footprint=((-0.5, -0.4), (0.5, -0.4), (0.5, 0.4), (-0.5, 0.4)),
                       odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0)
    pipe = Pipeline(cfg, detector=detector)
    ranges = np.full(N_BEAMS, 2.0)
    ranges[:60] = 0.1    # beams at -112 .. -83 deg hitting 0.1 m from a laser 0.3 m ahead of
    ranges[200] = 0.15   # base centre: inside the 1 x 0.8 m footprint; beam 200 (-12.5 deg) too
    scan = _wall_scan().replace(ranges=ranges)
    (res,) = pipe.scan("/l", scan)
    want = np.zeros(N_BEAMS, bool)
    want[:60] = True
    want[200] = True
    np.testing.assert_array_equal(~res.scan.valid, want)
    assert pipe.counters["self_masked_returns"] == 61


@pytest.mark.parametrize("bad", [dict(mask_deg=((10.0, 5.0),)), dict(mask_deg=((0, 400),))])
def test_bad_masks_are_refused_naming_the_key(bad):
    with pytest.raises(ValueError, match="mask_deg"):
        LaserConfig(topic="/l", **bad)
    with pytest.raises(ValueError, match="footprint"):
        FusionConfig(footprint=((0.0, 0.0), (1.0, 0.0)))


SPIN = 1.5        # rad/s: the robot turns on the spot
TIME_INC = 1.5e-4  # s per beam: a 67 ms sweep
PERSON = (1.2, 2.2)  # a person standing still, odom


def _spinning(t: float) -> tuple[float, float, float]:
    return (0.0, 0.0, -0.4 + SPIN * t)


def _skewed_scan(t: float, seq: int) -> Scan:
    """Beam i seen from the laser's pose at t + i * TIME_INC, as a real laser sweeps."""
    ranges = np.empty(N_BEAMS)
    for i in range(N_BEAMS):
        ranges[i] = laser_scan(t + i * TIME_INC, MOUNT, "front", seq,
                               people=(lambda _t: PERSON,), base=_spinning).ranges[i]
    return laser_scan(t, MOUNT, "front", seq, people=(), base=_spinning).replace(
        ranges=ranges, time_increment=TIME_INC)


def _person_errors(detector, deskew: bool) -> np.ndarray:
    cfg = FusionConfig(lasers=(LaserConfig(topic="/l", mount=MOUNT),), deskew=deskew,
                       odometry=OdometryConfig(source="odometry"), reorder_window_s=0.0)
    pipe = Pipeline(cfg, detector=detector)
    errors = []
    for k in range(12):
        t = k * 0.08
        for j in range(5):  # odometry at 62.5 Hz, past the scan's sweep
            pipe.odometry(t + j * 0.016, _spinning(t + j * 0.016))
        for res in pipe.scan("/l", _skewed_scan(t, k)):
            near = [d for d in res.odom_detections if d.score > 0.3
                    and math.hypot(d.x - PERSON[0], d.y - PERSON[1]) < 0.6]
            if near:
                best = max(near, key=lambda d: d.score)
                errors.append(math.hypot(best.x - PERSON[0], best.y - PERSON[1]))
    pipe.flush()
    return np.array(errors)


def test_deskew_puts_a_spinning_robots_detections_where_the_person_stands(detector):
    """Turning at 1.5 rad/s, the person's beams come 40-60 ms after the stamp: 0.06-0.09 rad,
    15-25 cm at 2.5 m. Measured: median error 0.04 m de-skewed, 0.20 m without."""
    fixed, skewed = _person_errors(detector, True), _person_errors(detector, False)
    assert len(fixed) >= 8 and len(skewed) >= 8
    assert np.median(fixed) < 0.07
    assert np.median(skewed) > np.median(fixed) + 0.08


def test_a_scan_keeps_its_time_increment_through_ros():
    from drow_detect.data import ros_convert as rc
    from types import SimpleNamespace as NS

    scan = _wall_scan().replace(time_increment=1e-4)
    msg = rc.encode_scan(scan)
    assert msg["time_increment"] == 1e-4
    header = NS(stamp=NS(sec=0, nanosec=0), frame_id="front")
    back = Scan.from_ros(NS(**{**msg, "header": header}))
    assert back.time_increment == 1e-4 and back == scan


def _standing_run(detector, base) -> Pipeline:
    cfg, det = _stationary(detector)
    pipe = Pipeline(cfg, detector=det)
    walker = lambda t: (2.0, -1.5 + 1.0 * t)  # noqa: E731 - walks across, near the laser
    for k in range(25):
        pipe.scan("/l", laser_scan(k * 0.08, MOUNT, "front", k, people=(walker,), base=base))
    pipe.flush()
    return pipe


def test_stationary_mode_warns_when_the_robot_moves(detector, caplog):
    standing = _standing_run(detector, lambda t: (0.0, 0.0, 0.0))
    assert standing.counters["moving_while_stationary"] == 0
    with caplog.at_level("WARNING", logger="fusion.pipeline"):
        moving = _standing_run(detector, lambda t: (-1.2 * t, 0.0, 0.0))  # backs away
    assert moving.counters["moving_while_stationary"] > 5
    assert moving.counters["tracked"] == 25  # a warning, not a refusal
    assert "the robot moves" in caplog.text and "give the log's odometry" in caplog.text

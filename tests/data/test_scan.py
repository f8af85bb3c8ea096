import math

import numpy as np
import pytest

from drow_detect.scan import DROW_ANGLE_MIN, DROW_N_BEAMS, Scan


def test_drow_geometry_matches_public_linspace():
    s = Scan.drow(np.ones(DROW_N_BEAMS))
    expected = np.radians(np.linspace(-112.25, 112.25, 450))
    np.testing.assert_allclose(s.angles, expected, atol=1e-12)
    assert s.angles[0] == pytest.approx(DROW_ANGLE_MIN)  # first beam is the rightmost


def test_negative_increment_angles_and_points():
    # MiR-like: starts at +135 deg and goes clockwise
    s = Scan(np.array([1.0, 2.0, 3.0]), math.radians(135), math.radians(-90))
    np.testing.assert_allclose(np.degrees(s.angles), [135, 45, -45])
    np.testing.assert_allclose(s.points(), [[-math.sqrt(0.5), math.sqrt(0.5)],
                                            [math.sqrt(2), math.sqrt(2)],
                                            [3 * math.sqrt(0.5), -3 * math.sqrt(0.5)]], atol=1e-12)
    assert s.beam_index(math.radians(45)) == pytest.approx(1.0)
    assert s.in_view(math.radians(0)) and s.in_view(math.radians(170))
    assert not s.in_view(math.radians(190)) and not s.in_view(math.radians(-100))
    assert s.beam_index(math.radians(135 - 360)) == pytest.approx(0.0)


def test_invalid_readings_are_no_return():
    r = np.array([0.0, np.nan, np.inf, -np.inf, 0.01, 5.0, 30.0, 2.0])
    s = Scan(r, 0.0, 0.01, range_min=0.05, range_max=29.0)
    np.testing.assert_array_equal(s.valid, [False, False, False, False, False, True, False, True])
    np.testing.assert_array_equal(s.filled(29.99), [29.99] * 5 + [5.0, 29.99, 2.0])
    assert s.points().shape == (2, 2)
    assert np.isnan(s.points(only_valid=False)[0]).all()


@pytest.mark.parametrize("kwargs, match", [
    (dict(ranges=np.zeros((2, 3)), angle_min=0.0, angle_increment=0.1), "1-D"),
    (dict(ranges=np.ones(3), angle_min=0.0, angle_increment=0.0), "non-zero"),
    (dict(ranges=np.ones(3), angle_min=math.nan, angle_increment=0.1), "angle_min"),
    (dict(ranges=np.ones(800), angle_min=0.0, angle_increment=0.01), "360"),
    (dict(ranges=np.ones(3), angle_min=0.0, angle_increment=0.1, range_min=5, range_max=1),
     "range_min"),
])
def test_bad_geometry_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scan(**kwargs)


def test_drow_constructor_refuses_wrong_beam_count():
    with pytest.raises(ValueError, match="450 beams"):
        Scan.drow(np.ones(449))


def test_from_ros_message_object():
    from sensor_msgs.msg import LaserScan  # the real Jazzy message class

    m = LaserScan()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 500_000_000
    m.header.frame_id = "front"
    m.angle_min, m.angle_max, m.angle_increment = 1.0, -1.0, -0.5
    m.range_min, m.range_max = 0.1, 10.0
    m.ranges = [1.0, float("nan"), 0.0, 11.0, 2.0]
    s = Scan.from_ros(m)
    assert s.stamp == 12.5 and s.frame_id == "front" and s.n_beams == 5
    np.testing.assert_allclose(s.angles, [1.0, 0.5, 0.0, -0.5, -1.0])
    np.testing.assert_array_equal(s.valid, [True, False, False, False, True])
    assert s.angle_max == pytest.approx(-1.0)


def _laser_message(n_ranges: int, angle_max: float, angle_min: float = -1.0,
                   increment: float = 0.01):
    from sensor_msgs.msg import LaserScan

    m = LaserScan()
    m.header.frame_id = "front"
    m.angle_min, m.angle_max, m.angle_increment = angle_min, angle_max, increment
    m.range_min, m.range_max = 0.1, 10.0
    m.ranges = [1.0] * n_ranges
    return m


def test_from_ros_refuses_ranges_that_disagree_with_the_angles():
    # angle_min -1.0 to angle_max 1.0 at 0.01 rad is 201 beams; a message with 150 lost 51
    with pytest.raises(ValueError, match=r"'front'.*angle_max 57\.296 deg is \+51\.0 increments"
                                         r".*201\.0 beams, but ranges has 150"):
        Scan.from_ros(_laser_message(150, 1.0))
    with pytest.raises(ValueError, match="ranges has 300"):
        Scan.from_ros(_laser_message(300, 1.0))
    with pytest.raises(ValueError, match="ranges has 201"):  # a flipped laser's sign forgotten
        Scan.from_ros(_laser_message(201, -1.0 + 200 * 0.01, increment=-0.01))


@pytest.mark.parametrize("beams_off", [-1.0, -0.5, 0.0, 1.0, 1.4])
def test_from_ros_takes_a_driver_one_beam_off(beams_off):
    # real drivers put angle_max one increment short or long (CARMEN's ROBOTLASER1: -1.015)
    for inc in (0.01, -0.01):
        m = _laser_message(201, -1.0 + (200 + beams_off) * inc, increment=inc)
        s = Scan.from_ros(m)
        assert s.n_beams == 201 and s.angle_max == pytest.approx(-1.0 + 200 * inc)


def test_scan_is_immutable_and_replace_copies():
    r = np.ones(4)
    s = Scan(r, 0.0, 0.1)
    r[0] = 9.0
    assert s.ranges[0] == 1.0
    with pytest.raises(ValueError):
        s.ranges[0] = 3.0
    s2 = s.replace(stamp=3.0)
    assert s2.stamp == 3.0 and s2.same_geometry(s) and s2 != s


def test_a_reading_above_range_max_is_no_return():
    """A flipped byte in a log without CRCs can turn inf into 3.4e38: above range_max it is no
    return, never an obstacle."""
    import numpy as np
    from drow_detect.scan import Scan
    s = Scan(np.array([3.4e38, 29.0, 29.0001, 5.0]), 0.0, 0.01, 0.05, 29.0)
    assert s.valid.tolist() == [False, True, False, True]
    assert len(s.points()) == 2

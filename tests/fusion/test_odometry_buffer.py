"""The pipeline's odometry buffer: interpolation, and refusing to guess."""

import math

import pytest

from fusion.config import OdometryConfig
from fusion.odometry_buffer import OdometryBuffer


def _buffer(**kw):
    return OdometryBuffer(OdometryConfig(**kw))


def test_interpolates_position_and_heading_along_the_shorter_arc():
    b = _buffer(max_gap_s=2.0)
    assert b.add(0.0, (0.0, 0.0, math.radians(170))) == (False, None)
    assert b.add(1.0, (0.4, 0.6, math.radians(-170))) == (False, None)
    pose, why = b.pose_at(0.5)
    assert why == "" and pose[:2] == pytest.approx((0.2, 0.3))
    assert abs(math.remainder(pose[2] - math.pi, 2 * math.pi)) < 1e-9  # through 180, not 0


def test_late_stopped_gaps_and_early_stamps_give_no_pose():
    b = _buffer(tolerance_s=0.1, max_gap_s=0.5)
    assert b.pose_at(0.0) == (None, "no odometry yet")
    b.add(0.0, (0.0, 0.0, 0.0))
    b.add(0.2, (0.1, 0.0, 0.0))
    b.add(1.2, (0.5, 0.0, 0.0))  # a gap of 1 s
    assert b.pose_at(0.25)[1].startswith("odometry has a gap")
    assert b.pose_at(1.2)[0] == pytest.approx((0.5, 0.0, 0.0))  # exactly on the sample after it
    assert "late or stopped" in b.pose_at(1.5)[1]
    assert b.pose_at(1.25)[0] is not None  # within the tolerance of the end
    assert "before the buffered" in b.pose_at(-0.5)[1]


def test_jumps_restart_the_buffer_and_bad_messages_are_refused():
    b = _buffer(max_jump_m=1.0, max_turn_deg=45.0)
    b.add(0.0, (0.0, 0.0, 0.0))
    jumped, why = b.add(0.1, (3.0, 0.0, 0.0))
    assert jumped and why.startswith("moves 3.00 m") and len(b) == 1
    jumped, why = b.add(0.2, (3.0, 0.0, math.radians(90)))
    assert jumped and why.startswith("turns 90.0 deg")
    assert b.add(0.2, (3.0, 0.0, 0.0)) == (False, "repeats stamp 0.200000")
    assert b.add(0.1, (3.0, 0.0, 0.0))[1].startswith("out of order")
    with pytest.raises(ValueError, match="finite"):
        b.add(0.3, (float("nan"), 0.0, 0.0))


def test_a_gap_keeps_the_poses_a_held_scan_needs_for_at_most_hold_s():
    """Odometry that goes on 5 s later would forget every pose before the gap (keep_s 5 s);
    a scan still held at 1.2 s keeps those it needs, but not past HOLD_S."""
    from fusion.odometry_buffer import HOLD_S

    def filled(keep_from):
        buf = OdometryBuffer(OdometryConfig(), keep_s=5.0)
        for k in range(76):  # 0 .. 1.5 s at 50 Hz
            buf.add(0.02 * k, (0.02 * k, 0.0, 0.0), keep_from=keep_from)
        return buf

    plain, held = filled(math.inf), filled(1.2)
    plain.add(6.6, (1.6, 0.0, 0.0))
    held.add(6.6, (1.6, 0.0, 0.0), keep_from=1.2)
    assert plain.pose_at(1.2)[0] is None and "before the buffered" in plain.pose_at(1.2)[1]
    assert held.pose_at(1.2)[0] == pytest.approx((1.2, 0.0, 0.0))
    assert len(held) < 76  # what no held scan needs still goes
    held.add(6.6 + HOLD_S + 1.0, (1.7, 0.0, 0.0), keep_from=1.2)
    assert held.pose_at(1.2)[0] is None and len(held) == 2

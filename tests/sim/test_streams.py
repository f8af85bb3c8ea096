"""Independent random streams: seed + split fix the scenario whatever the sensor model.

What is compared, and why: `SimFrame.truth` lists every agent's true state in the laser frame
(no field-of-view, range or visibility filter). It depends only on the area, the agents'
trajectories and the robot's true path, so it must be bit-identical across sensor variants.
`SimFrame.gt` is *not* compared for equality: its visibility test (>= `min_returns` returns on
the object) legitimately depends on the sensor (beam layout, noise, dropouts), so across sensor
variants we only check that every listed object is exactly its `truth` entry.
"""

import math

from dataclasses import replace

import numpy as np
import pytest

from evaluation.sim.config import SimConfig
from evaluation.sim.raycast import BeamGeometry, cast
from evaluation.sim.simulator import STREAM_NAMES, Recording, RecordingStreams

BASE = SimConfig()
MIRRORED = SimConfig.model_validate({"sensor": {"angle_min_deg": 112.25, "angle_increment_deg": -0.5}})
COARSE = SimConfig.model_validate({"sensor": {"n_beams": 226, "angle_increment_deg": 1.0}})
NOISY = SimConfig.model_validate({"sensor": {"noise_a": 0.05, "noise_b": 0.02, "dropout_p": 0.2,
                                             "mixed_pixel_p": 0.9}})
ODOM = SimConfig.model_validate({"robot": {"odometry": {"scale_sigma_v": 0.1, "noise_ds_per_sqrt_m": 0.2}}})
N = 600  # the reviewer's case: seed 5, 600 frames (544 ground-truth frames differed before the fix)


def _pairs(cfg_b, seed=5, n=N, split="train"):
    ra, rb = Recording(BASE, split, seed), Recording(cfg_b, split, seed)
    return ra, rb, zip(ra.frames(n), rb.frames(n))


def _assert_same_scenario(fa, fb):
    assert fa.truth == fb.truth  # every agent's id, class, position and velocity; seq and stamp
    assert fa.base_pose == fb.base_pose and fa.laser_pose == fb.laser_pose
    truth = {o.id: o for o in fa.truth.objects}
    for o in fb.gt.objects + fa.gt.objects:  # what each sensor lists is the true state (with
        assert truth[o.id] == replace(o, returns=None)  # the returns this sensor got on it)


@pytest.mark.parametrize("cfg_b", [MIRRORED, COARSE, NOISY], ids=["mirrored", "226beams", "noisy"])
def test_sensor_settings_do_not_change_the_world(cfg_b):
    """Mirrored / coarser / noisier sensors: same area, agents' true states, robot path, odometry
    and stamps on every frame (the truth frames, not the sensor-dependent visibility filter)."""
    ra, rb, pairs = _pairs(cfg_b)
    assert np.array_equal(ra.world.segments, rb.world.segments)
    assert np.array_equal(ra.world.circles, rb.world.circles)
    for fa, fb in pairs:
        _assert_same_scenario(fa, fb)
        assert fa.odom == fb.odom and fa.scan.stamp == fb.scan.stamp and fa.scan.seq == fb.scan.seq
    for name in STREAM_NAMES[1:5]:  # robot, odometry, agents, clock consumed identically
        sa = getattr(ra.streams, name).bit_generator.state
        assert sa == getattr(rb.streams, name).bit_generator.state, name


def test_odometry_noise_does_not_change_the_true_path_or_the_scans():
    ra, rb, pairs = _pairs(ODOM, n=200)
    moved = 0.0
    for fa, fb in pairs:
        _assert_same_scenario(fa, fb)
        assert fa.scan == fb.scan and fa.gt == fb.gt  # the sensor stream is untouched too
        moved = max(moved, math.dist(fa.odom[:2], fb.odom[:2]))
    assert moved > 1e-3  # the odometry itself did change


def test_mirrored_sensor_sees_the_mirror_image():
    """Noise-free casts (no see-through draws) of the two lasers at each frame are exact mirror
    images. The recorded, noisy scans are mirror images up to noise: on every frame the median
    per-beam |difference| over the beams both lasers return is < 5 cm (it is ~2 cm, the range
    noise). The medians of the valid ranges are compared statistically, not per frame: dark,
    shiny and glass surfaces drop 35-50 % of hits at random, so the two lasers keep different
    subsets and a few frames' medians legitimately differ by more (seed 5: 14 of 600 > 5 cm,
    typical 6 mm). GT visibility agrees on nearly all (frame, object) pairs (it may differ where
    an object has about min_returns hits)."""
    ra, rb, pairs = _pairs(MIRRORED)
    ga = BeamGeometry(450, BASE.sensor.angle_min, BASE.sensor.angle_increment, BASE.sensor.range_max)
    gb = BeamGeometry(450, MIRRORED.sensor.angle_min, MIRRORED.sensor.angle_increment,
                      MIRRORED.sensor.range_max)
    listed_a, listed_b, gaps = set(), set(), []
    for fa, fb in pairs:
        _assert_same_scenario(fa, fb)
        lx, ly, lyaw = fa.laser_pose
        hit = []
        for rec, geom in ((ra, ga), (rb, gb)):
            ac, asg = rec.agents.primitives()
            hit.append(cast(geom, lx, ly, lyaw, np.concatenate([rec.world.circles, ac]),
                            np.concatenate([rec.world.segments, asg])))
        da, db = hit[0].dist, hit[1].dist[::-1]
        assert np.array_equal(np.isinf(da), np.isinf(db))
        fin = np.isfinite(da)
        assert np.allclose(da[fin], db[fin], rtol=0, atol=1e-9)
        a, b = fa.scan.ranges, fb.scan.ranges[::-1]
        both = np.isfinite(a) & np.isfinite(b)
        assert both.sum() > 50  # not a vacuous comparison
        assert np.median(np.abs(a[both] - b[both])) < 0.05
        gaps.append(abs(np.median(a[np.isfinite(a)]) - np.median(b[np.isfinite(b)])))
        listed_a |= {(fa.index, o.id) for o in fa.gt.objects}
        listed_b |= {(fb.index, o.id) for o in fb.gt.objects}
    gaps = np.array(gaps)
    assert np.median(gaps) < 0.01 and (gaps < 0.05).mean() >= 0.95
    assert len(listed_a) > 100
    assert len(listed_a & listed_b) >= 0.9 * len(listed_a | listed_b)


def test_noise_settings_reuse_the_same_random_numbers():
    """Noise, dropout and mixed-pixel settings change what the same sensor draws mean, not how many
    there are: the sensor stream ends in the same state, and (same draws, bigger dropout_p) every
    no-return of the default sensor is also one of the noisy sensor (up to the rare beam where a
    mixed pixel or the larger noise moves a reading across range_min/range_max)."""
    ra, rb, pairs = _pairs(NOISY, n=100)
    lost_a = kept_b = 0
    for fa, fb in pairs:
        _assert_same_scenario(fa, fb)
        none_a = np.isinf(fa.scan.ranges)
        lost_a += int(none_a.sum())
        kept_b += int((none_a & np.isfinite(fb.scan.ranges)).sum())
    assert lost_a > 0 and kept_b <= 0.01 * lost_a
    assert ra.streams.sensor.bit_generator.state == rb.streams.sensor.bit_generator.state


def test_streams_are_deterministic_and_distinct():
    # the spawn order is fixed (append only): reordering would change every recording
    assert STREAM_NAMES == ("area", "robot", "odometry", "agents", "clock", "sensor",
                            "variety", "bodies", "extras", "artefacts")
    a, b = RecordingStreams.spawn("val", 3, 1), RecordingStreams.spawn("val", 3, 1)
    first = {n: getattr(a, n).random() for n in STREAM_NAMES}
    assert first == {n: getattr(b, n).random() for n in STREAM_NAMES}
    assert len(set(first.values())) == len(STREAM_NAMES)

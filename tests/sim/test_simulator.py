"""The frame generator: determinism, split-disjoint areas, ground truth where the rays hit."""

import math

import numpy as np
import pytest

from evaluation.sim.config import SimConfig
from evaluation.sim.simulator import Recording, recordings
from evaluation.sim.world import recording_seed

CFG = SimConfig()


def _frames(split="train", seed=0, k=0, n=60, kind=None, cfg=CFG):
    rec = Recording(cfg, split, seed, k, kind)
    return rec, list(rec.frames(n))


def test_same_seed_same_scans_and_ground_truth():
    _, a = _frames(seed=5)
    _, b = _frames(seed=5)
    for fa, fb in zip(a, b):
        assert fa.scan == fb.scan
        assert fa.gt == fb.gt
        assert fa.odom == fb.odom
        assert fa.annotated == fb.annotated
    _, c = _frames(seed=6)
    assert not np.array_equal(a[0].scan.ranges, c[0].scan.ranges)


def test_splits_never_share_an_area():
    areas = {}
    for split in ("train", "val", "test"):
        rec = Recording(CFG, split, 7, 0)
        areas[split] = (rec.world.kind, rec.world.segments.copy(), rec.world.circles.copy())
    for s1, s2 in (("train", "val"), ("train", "test"), ("val", "test")):
        k1, seg1, c1 = areas[s1]
        k2, seg2, c2 = areas[s2]
        assert seg1.shape != seg2.shape or not np.allclose(seg1, seg2)
    # seed material differs by split code for every seed/k, so the streams differ by construction
    assert recording_seed("train", 3, 0).entropy != recording_seed("val", 3, 0).entropy


def test_recording_cut_and_stems():
    cfg = SimConfig.model_validate({"recording": {"scans_per_recording": 40}})
    recs = [(r.stem, n) for r, n in recordings(cfg, "val", 2, 100)]
    assert recs == [("sim-val-2-0", 40), ("sim-val-2-1", 40), ("sim-val-2-2", 20)]


def test_scan_geometry_stamps_and_seq():
    rec, frames = _frames(n=30)
    s = frames[0].scan
    assert s.n_beams == 450 and s.angle_min == pytest.approx(math.radians(-112.25))
    assert s.angle_increment == pytest.approx(math.radians(0.5))
    stamps = np.array([f.scan.stamp for f in frames])
    assert np.all(np.diff(stamps) > 0)
    assert np.diff(stamps).mean() == pytest.approx(1 / 13.0, rel=0.02)
    assert [f.scan.seq for f in frames] == list(range(rec.seq0, rec.seq0 + 30))
    assert [f.index for f in frames] == list(range(30))
    # no-return readings are inf in the Scan (the DROW writer turns them into 29.96)
    assert np.all(np.isinf(s.ranges[~s.valid]))


def test_ground_truth_centre_is_where_the_rays_hit():
    """Returns from an object (by its primitives) cluster around its GT centre within its size."""
    size = {"wheelchair": 0.75, "walker": 0.8, "person": 0.4}  # max extent from the centre
    checked = {c: 0 for c in size}
    for seed in range(3):
        rec = Recording(CFG, "train", seed, 0, "hall")
        for f in rec.frames(40):
            pts = f.scan.points(only_valid=False)
            lx, ly, lyaw = f.laser_pose
            for o in f.gt.objects:
                assert f.returns[o.id] >= CFG.ground_truth.min_returns
                # the beams whose return lies within the object's size around its centre
                near = np.hypot(pts[:, 0] - o.x, pts[:, 1] - o.y) < size[o.cls]
                assert near.sum() >= 1
                checked[o.cls] += 1
    assert all(v > 0 for v in checked.values()), checked


def test_ground_truth_frames_and_velocities():
    rec = Recording(CFG, "test", 1, 0, "hall")
    frames = list(rec.frames(80))
    f = frames[-1]
    lx, ly, lyaw = f.laser_pose
    a = rec.agents
    for o in f.gt.objects:
        j = int(np.flatnonzero(a.ids == o.id)[0])
        # back to the area frame: rotate by the laser yaw and add the laser position
        wx = lx + math.cos(lyaw) * o.x - math.sin(lyaw) * o.y
        wy = ly + math.sin(lyaw) * o.x + math.cos(lyaw) * o.y
        assert (wx, wy) == pytest.approx(tuple(a.pos[j]), abs=1e-9)
        wvx = math.cos(lyaw) * o.vx - math.sin(lyaw) * o.vy
        wvy = math.sin(lyaw) * o.vx + math.cos(lyaw) * o.vy
        assert (wvx, wvy) == pytest.approx(tuple(a.vel[j]), abs=1e-9)
        assert o.cls == a.cls[j]
        r, phi = o.polar
        assert abs(phi) <= math.radians(112.5) and r <= CFG.ground_truth.max_range


def test_annotations_are_the_ground_truth_of_annotated_scans():
    _, frames = _frames(n=120, kind="hall")
    for f in frames:
        assert f.annotated == ((f.index // 100) % 4 == 0 and (f.index % 100) % 5 == 0)
        if not f.annotated:
            assert f.annotations is None
            continue
        assert f.annotations.seq == f.scan.seq
        n = sum(len(v) for v in f.annotations.centres.values())
        assert n == len(f.gt.objects)
        assert set(f.annotations.centres) == {"wheelchair", "walker", "person"}


def test_identities_persist_and_things_move():
    rec, frames = _frames(n=200, kind="hall", seed=2)
    ids = [o.id for f in frames for o in f.gt.objects]
    assert len(set(ids)) >= 3
    moved = np.hypot(*(np.array(frames[-1].base_pose[:2]) - np.array(frames[0].base_pose[:2])))
    assert moved > 0.3
    speeds = [math.hypot(o.vx, o.vy) for f in frames for o in f.gt.objects]
    assert max(speeds) > 0.2 and max(speeds) < 1.6
    assert min(speeds) == 0.0  # someone stands or is parked


def test_odometry_is_noisy_and_drifts_but_follows_the_motion():
    rec, frames = _frames(n=400, kind="corridor", seed=5)  # a seed whose robot drives (> 3 m)
    true = np.array([f.base_pose for f in frames])
    odom = np.array([f.odom for f in frames])
    # compare motion relative to the first pose (odometry has its own origin)
    def rel(p):
        d = p[:, :2] - p[0, :2]
        c, s = math.cos(-p[0, 2]), math.sin(-p[0, 2])
        return np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], 1)
    t, o = rel(true), rel(odom)
    travelled = np.hypot(*np.diff(true[:, :2], axis=0).T).sum()
    assert travelled > 3.0
    err = np.hypot(*(t - o).T)
    assert err[-1] > 1e-3  # not the true pose
    assert err[-1] < 0.2 * travelled + 0.1  # but close to it


def test_every_class_is_seen_in_every_split():
    for split in ("train", "val", "test"):
        seen = set()
        for k in range(2):
            rec = Recording(CFG, split, 0, k)
            for f in rec.frames(150):
                seen.update(o.cls for o in f.gt.objects)
        assert seen == {"wheelchair", "walker", "person"}, (split, seen)

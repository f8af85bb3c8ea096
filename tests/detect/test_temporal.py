"""Temporal inputs: re-projection of past scans, the scan history, temporal windows and models."""

import math

import numpy as np
import pytest
import torch

from drow_detect.checkpoint import load_checkpoint, save_checkpoint
from drow_detect.config import DetectorConfig, TemporalConfig
from drow_detect.cutout import cutout_windows, temporal_windows
from drow_detect.data.odometry import OdometryError, OdometryTrack
from drow_detect.data.sources import annotated_inputs
from drow_detect.detector import Detector
from drow_detect.fast import FoldedDrowNet, FusedDrowNet, fast_network
from drow_detect.network import DrowNet
from drow_detect.poses import compose, relative
from drow_detect.scan import DROW_N_BEAMS, Scan
from drow_detect.temporal import ScanHistory, align_scan, fill_single_holes, project_points
from drow_detect.training import build_windows
from tests.synthetic import cast_discs, moving_split, synthetic_split

PAD = 29.99


def temporal_config(scans: int = 5, **kw) -> DetectorConfig:
    return DetectorConfig(temporal=TemporalConfig(scans=scans, **kw))


def random_temporal_net(scans: int, seed: int = 0) -> DrowNet:
    gen = torch.Generator().manual_seed(seed)
    net = DrowNet(3, in_channels=scans)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.Conv1d) and m is not net.head:  # seeded, He-style
                fan_in = m.weight.shape[1] * m.weight.shape[2]
                m.weight.copy_(torch.randn(m.weight.shape, generator=gen) * (2.0 / fan_in) ** 0.5)
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.copy_(torch.rand(m.num_features, generator=gen) - 0.5)
                m.running_var.copy_(torch.rand(m.num_features, generator=gen) + 0.5)
        net.head.weight.copy_(torch.randn(net.head.weight.shape, generator=gen) * 0.05)
        net.head.bias.copy_(torch.randn(net.head.bias.shape, generator=gen) * 0.1)
    return net.eval()


# -- poses and re-projection ----------------------------------------------------------------


def test_compose_and_relative_are_inverse():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = tuple(rng.uniform(-3, 3, 3))
        b = tuple(rng.uniform(-3, 3, 3))
        np.testing.assert_allclose(relative(a, compose(a, b)), b, atol=1e-12)
    # hand case: a quarter turn, then one metre forward ends up one metre to the left
    np.testing.assert_allclose(compose((0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)),
                               (0.0, 1.0, math.pi / 2), atol=1e-12)


def test_alignment_at_the_same_pose_is_the_scan_itself():
    r = np.random.default_rng(1).uniform(1.0, 8.0, DROW_N_BEAMS)
    r[50:60] = np.nan
    scan = Scan.drow(r)
    pose = (1.0, -2.0, 0.7)
    got = align_scan(scan, pose, scan, pose)
    np.testing.assert_allclose(got[scan.valid], r[scan.valid], rtol=1e-12)
    assert np.isnan(got[50:60]).all()


def test_one_return_lands_on_the_beam_brute_force_says():
    now = Scan.drow(np.full(DROW_N_BEAMS, 5.0))
    r = np.full(DROW_N_BEAMS, np.nan)
    r[300] = 4.0
    past = Scan.drow(r)
    past_pose, now_pose = (0.3, 0.1, 0.2), (1.0, -0.4, -0.1)
    got = align_scan(past, past_pose, now, now_pose)
    # the point in the odometry frame, then in the current laser frame, by hand
    a = past.angles[300] + past_pose[2]
    wx, wy = past_pose[0] + 4.0 * math.cos(a), past_pose[1] + 4.0 * math.sin(a)
    dx, dy = wx - now_pose[0], wy - now_pose[1]
    c, s = math.cos(now_pose[2]), math.sin(now_pose[2])
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    beam = int(np.argmin(np.abs(now.angles - math.atan2(ly, lx))))
    assert np.flatnonzero(~np.isnan(got)).tolist() == [beam]
    assert got[beam] == pytest.approx(math.hypot(lx, ly), rel=1e-12)


def test_a_static_world_seen_while_moving_aligns_with_the_current_scan():
    discs = np.array([[3.0, 0.5, 0.3], [4.0, -1.0, 0.3], [2.5, -0.3, 0.25]])
    past_pose, now_pose = (0.0, 0.0, 0.0), (0.3, 0.05, 0.08)  # 4 scans at walking speed
    past = Scan.drow(cast_discs(past_pose, discs))
    now = Scan.drow(cast_discs(now_pose, discs))
    got = align_scan(past, past_pose, now, now_pose)
    both = ~np.isnan(got) & now.valid
    assert both.sum() > 0.9 * now.valid.sum() > 200  # few holes where the past saw the world
    # the re-projected past scan reads what the current scan reads, up to the binning to the
    # nearest beam (a quarter of a degree: centimetres on the discs, more on the far, oblique
    # wall)
    near = both & (now.ranges < 5.0)
    err = np.abs(got - now.ranges)
    assert near.sum() > 30
    assert np.median(err[near]) < 0.01 and np.percentile(err[near], 90) < 0.05
    assert np.median(err[both] / now.ranges[both]) < 0.01
    # without the motion (the past scan as it was) the same beams are far off
    raw = np.abs(past.ranges - now.ranges)
    assert np.median(raw[near]) > 5 * np.median(err[near])


def test_alignment_with_a_negative_increment_mirrors_the_positive_one():
    discs = np.array([[3.0, 0.5, 0.3], [4.0, -1.0, 0.3]])
    past_pose, now_pose = (0.0, 0.0, 0.0), (0.2, 0.1, 0.15)
    pos_past, pos_now = (Scan.drow(cast_discs(p, discs)) for p in (past_pose, now_pose))

    def reversed_scan(sc):  # the same beams listed from the left: negative increment
        return Scan(sc.ranges[::-1], sc.angle_max, -sc.angle_increment)

    got = align_scan(reversed_scan(pos_past), past_pose, reversed_scan(pos_now), now_pose)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(align_scan(pos_past, past_pose, pos_now,
                                                                       now_pose))[::-1])
    want = align_scan(pos_past, past_pose, pos_now, now_pose)[::-1]
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-12)


def test_a_large_mount_with_yaw_must_be_right_to_align_a_turning_robot(tmp_path):
    mount = (0.5, 0.2, 0.5)
    split = moving_split(tmp_path / "m", 6, seed=4, speed=0.8, turn=2.0, mount=mount)

    def misfit(cfg_mount):
        cfg = temporal_config(5, laser_mount=cfg_mount)
        (scan, _, ch), = [x for x in annotated_inputs(split, cfg) if x[0].seq == 5]
        near = scan.valid & (ch[4] < 20) & (scan.ranges < 6)
        return float(np.median(np.abs(ch[4] - ch[0])[near]))

    right = misfit(mount)
    assert right < 0.02
    for wrong in ((0.0, 0.0, 0.0), (-0.5, -0.2, -0.5), (0.5, 0.2, 0.0), (0.5, -0.2, 0.5)):
        assert misfit(wrong) > 3 * right, wrong


def test_one_beam_holes_on_a_surface_are_filled_and_depth_edges_are_not():
    nan = np.nan
    r = np.array([2.0, nan, 2.04, 2.0, nan, 5.0, nan, nan, 3.0, nan])
    got = fill_single_holes(r)
    # 2.0 | 2.04: same surface, filled with the mean; 2.0 | 5.0: a depth edge, kept; the
    # two-beam hole and the hole at the end stay
    np.testing.assert_allclose(got, [2.0, 2.02, 2.04, 2.0, nan, 5.0, nan, nan, 3.0, nan])
    # a wall the robot came 0.3 m closer to: its returns spread over more beams (a sixth of
    # the beams ahead would be holes), and the re-projected past scan has none left on it
    past = Scan.drow(cast_discs((0.0, 0.0, 0.0), np.zeros((0, 3)), wall_x=1.5))
    now = Scan.drow(cast_discs((0.3, 0.0, 0.0), np.zeros((0, 3)), wall_x=1.5))
    raw = project_points(past.points(), (0, 0, 0), (0.3, 0, 0), now)
    ahead = np.abs(now.angles) < 0.5
    assert not np.isnan(raw[ahead]).any()


# -- history ----------------------------------------------------------------------------------


def constant_scan(value: float, stamp: float) -> Scan:
    return Scan.drow(np.full(DROW_N_BEAMS, value), stamp=stamp)


def test_history_takes_every_stride_th_scan_and_repeats_the_oldest_at_the_start():
    h = ScanHistory(TemporalConfig(scans=3, stride=2))
    pose = (0.0, 0.0, 0.0)
    firsts = []
    for i in range(6):
        ch = h.step(constant_scan(1.0 + i, 0.1 * i), pose, PAD)
        assert ch.shape == (3, DROW_N_BEAMS)
        firsts.append(np.round(ch[:, 0], 9).tolist())
    # scan i's channels: i, i - 2, i - 4 (the oldest one held, or itself, where none)
    assert firsts == [[1, 1, 1], [2, 1, 1], [3, 1, 1], [4, 2, 1], [5, 3, 1], [6, 4, 2]]


@pytest.mark.parametrize("stamp, pose, words", [
    (5.0, (0.0, 0.0, 0.0), "gap"),
    (0.1, (2.0, 0.0, 0.0), "jumps"),
    (0.1, (0.0, 0.0, 1.2), "turns 68.8 deg"),
    (0.0, (0.0, 0.0, 0.0), "does not increase"),
])
def test_history_breaks_on_gaps_jumps_and_stamps_going_back(stamp, pose, words, caplog):
    h = ScanHistory(TemporalConfig(scans=2))
    h.step(constant_scan(3.0, 0.0), (0.0, 0.0, 0.0), PAD)
    with caplog.at_level("WARNING", logger="drow_detect.temporal"):
        ch = h.step(constant_scan(4.0, stamp), pose, PAD)
    assert h.breaks == 1 and words in h.last_break
    assert words in caplog.text and "history restarts" in caplog.text
    assert ch[1, 0] == 4.0  # nothing from before the break: the scan itself
    assert len(h) == 1


def test_history_refuses_a_non_finite_pose():
    h = ScanHistory(TemporalConfig(scans=2))
    with pytest.raises(ValueError, match="laser pose of the scan at stamp 0.000000 must be finite"):
        h.step(constant_scan(3.0, 0.0), (0.0, float("nan"), 0.0), PAD)


# -- odometry ---------------------------------------------------------------------------------


def test_odometry_interpolates_the_heading_across_pi():
    track = OdometryTrack([0.0, 1.0], [(0.0, 0.0, math.pi - 0.1), (2.0, 4.0, -math.pi + 0.1)],
                          "test")
    x, y, phi = track.at(0.5)
    assert (x, y) == pytest.approx((1.0, 2.0))
    assert abs(math.remainder(phi - math.pi, 2 * math.pi)) < 1e-9  # through pi, not through 0
    with pytest.raises(OdometryError, match="test: no odometry at stamp 3.000000"):
        track.at(3.0)


def test_odometry_refuses_to_interpolate_across_a_gap():
    track = OdometryTrack([0.0, 0.1, 5.0], [(0, 0, 0), (0.1, 0, 0), (5, 0, 0)], "odo",
                          max_gap_s=1.0)
    assert track.at(0.05)[0] == pytest.approx(0.05)
    with pytest.raises(OdometryError, match=r"odo: no odometry at stamp 2\.000000 \(a gap from "):
        track.at(2.0)


# -- windows ----------------------------------------------------------------------------------


def test_static_channels_give_equal_windows_and_past_depths_centre_on_the_current_r():
    cfg = DetectorConfig().cutout
    r = np.random.default_rng(2).uniform(2.0, 6.0, DROW_N_BEAMS)
    ch = np.stack([r, r, r + 0.25])
    w = temporal_windows(ch, Scan.drow(r).angle_increment, cfg)
    assert w.shape == (DROW_N_BEAMS, 3, 48)
    single = cutout_windows(r, Scan.drow(r).angle_increment, cfg)
    np.testing.assert_array_equal(w[:, 0], single)
    np.testing.assert_array_equal(w[:, 1], single)
    # 25 cm farther everywhere: the unclamped windows shifted by 0.25 / H, then clamped
    free = cutout_windows(r, Scan.drow(r).angle_increment, cfg.model_copy(update={"clamp": False}))
    np.testing.assert_allclose(w[:, 2], np.clip(free + 0.25, -1.0, 1.0), atol=1e-6)


# -- network, fast paths, detector ----------------------------------------------------------------


def test_temporal_fast_paths_equal_eager():
    net = random_temporal_net(5, seed=1)
    x = torch.rand(200, 5, 48) * 2 - 1
    with torch.inference_mode():
        ref = net(x)
        assert ref.abs().max() > 0.1
        for impl in (FoldedDrowNet(net).eval(), FusedDrowNet(net), fast_network(net),
                     fast_network(net, prefer="traced")):
            for b in (1, 7, 200):
                np.testing.assert_allclose(impl(x[:b]).numpy(), ref[:b].numpy(), atol=1e-4)
    assert isinstance(fast_network(net), FusedDrowNet)


def test_a_temporal_detector_needs_inputs_and_detects_a_sequence():
    cfg = temporal_config(3, stride=1).model_copy(
        update={"voting": DetectorConfig().voting.model_copy(update={"threshold": 0.0})})
    det = Detector(random_temporal_net(3, seed=2), cfg)
    discs = np.array([[3.0, 0.5, 0.3], [4.0, -1.0, 0.3]])
    poses = [(0.1 * i, 0.0, 0.02 * i) for i in range(5)]
    scans = [Scan.drow(cast_discs(p, discs), stamp=0.08 * i) for i, p in enumerate(poses)]
    with pytest.raises(ValueError, match="temporal"):
        det.detect(scans[0])
    seq = list(det.detect_sequence(zip(scans, poses), batch_scans=2))
    # the same detections from inputs built by hand with one history
    h = ScanHistory(cfg.temporal)
    inputs = [h.step(s, p, PAD) for s, p in zip(scans, poses)]
    # whose past channels are the earlier scans re-projected (not copies of the current one)
    prev = align_scan(scans[3], poses[3], scans[4], poses[4])
    np.testing.assert_array_equal(inputs[4][1], np.where(np.isnan(prev), PAD, prev))
    assert np.abs(inputs[4][1] - inputs[4][0]).max() > 0.05
    # base poses: the mount is composed in (the poses above taken as the base's this time)
    mount = (0.3, -0.1, 0.2)
    laser = [compose(p, mount) for p in poses]
    want = list(det.detect_sequence(zip(scans, laser)))
    got = list(det.with_laser_mount(mount).detect_sequence(zip(scans, poses), base_poses=True))
    assert [[(d.x, d.y) for d in a] for a in got] == [[(d.x, d.y) for d in a] for a in want]
    assert [[(d.x, d.y) for d in a] for a in got] != [[(d.x, d.y) for d in a] for a in seq]
    ref = det.detect_batch(scans, inputs)
    assert len(seq) == 5 and [len(d) for d in seq] == [len(d) for d in ref]
    assert sum(len(d) for d in seq) > 0
    # other batch shapes: oneDNN may sum in another order (float32, 1e-7 of a 13-m position)
    for a, b in zip(seq, ref):
        for da, db in zip(a, b):
            assert da.cls == db.cls and (da.x, da.y) == pytest.approx((db.x, db.y), abs=1e-4)
    with pytest.raises(ValueError, match=r"inputs must be \(3, 450\)"):
        det.detect_batch(scans[:1], [inputs[0][:2]])
    with pytest.raises(ValueError, match="first input channel is not this scan"):
        det.detect_batch(scans[1:2], [inputs[0]])


def test_a_single_scan_detector_ignores_poses_in_a_sequence():
    from tests.detect.helpers import random_net
    det = Detector(random_net(3, seed=4), DetectorConfig())
    scans = [Scan.drow(cast_discs((0.1 * i, 0, 0), np.array([[3.0, 0.0, 0.3]])), stamp=i)
             for i in range(3)]
    seq = list(det.detect_sequence((s, None) for s in scans))
    ref = det.detect_batch(scans)
    assert [[(d.x, d.y) for d in a] for a in seq] == [[(d.x, d.y) for d in b] for b in ref]


def test_temporal_checkpoint_round_trip_and_channel_mismatch(tmp_path):
    cfg = temporal_config(4, laser_mount=(0.25, 0.0, 0.0))
    path = save_checkpoint(tmp_path / "t.pt", random_temporal_net(4), cfg)
    state, back = load_checkpoint(path)
    assert back.temporal == cfg.temporal
    assert Detector.load(path).temporal
    with pytest.raises(ValueError, match="input channel"):
        Detector(random_temporal_net(4), DetectorConfig())


# -- data -------------------------------------------------------------------------------------


def test_training_windows_of_a_moving_robot(tmp_path):
    split = moving_split(tmp_path / "train", 12, seed=3, annotate_every=3, mount=(0.25, 0.0, 0.0))
    cfg = temporal_config(3, stride=2, laser_mount=(0.25, 0.0, 0.0))
    ws = build_windows([split], cfg)
    assert ws.n_scans == 4 and ws.windows.shape[1:] == (3, 48)
    assert (ws.labels > 0).sum() > 20
    # the world is static and the odometry exact, so past channels agree with the current one
    # on object windows, up to depth edges that moved and what the past did not see
    fg = ws.labels > 0
    aligned = np.median(np.abs(ws.windows[fg, 2] - ws.windows[fg, 0]), axis=1)
    assert (aligned < 0.05).mean() > 0.9
    # the same drive with odometry that says the robot stood still: no alignment, far worse
    still = moving_split(tmp_path / "still", 12, seed=3, annotate_every=3,
                         mount=(0.25, 0.0, 0.0), true_odometry=False)
    ws_s = build_windows([still], cfg)
    fg_s = ws_s.labels > 0
    np.testing.assert_array_equal(ws_s.windows[:, 0], ws.windows[:, 0])  # same scans
    unaligned = np.median(np.abs(ws_s.windows[fg_s, 2] - ws_s.windows[fg_s, 0]), axis=1)
    assert (unaligned < 0.05).mean() < 0.6


def test_temporal_inputs_without_odometry_name_the_file(tmp_path):
    split = synthetic_split(tmp_path / "s", 2, seed=0)  # writes an empty .odom2
    with pytest.raises(OdometryError, match=r"synthetic-0\.bag\.odom2: a temporal model needs"):
        list(annotated_inputs(split, temporal_config(2)))
    # a single-scan model reads the same data without odometry
    assert len(list(annotated_inputs(split, DetectorConfig()))) == 2

"""Real-recording windows: labels inside the region, static background outside, movers left out."""

import math

import numpy as np
import pytest

from drow_detect.config import DetectorConfig
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.data import ros_convert as rc
from drow_detect.cutout import scan_cutouts
from drow_detect.real_windows import recording_windows, static_model
from drow_detect.scan import Scan

N = 181
INC = math.radians(1.0)
A0 = math.radians(-90.0)
ANGLES = A0 + INC * np.arange(N)


def _scan(i: int, mover_beam: int | None, person_beam: int | None) -> Scan:
    """A wall 4 m away (tiny noise); a 'mover' at 2 m on beams around mover_beam, a labelled
    person at 2 m on beams around person_beam."""
    rng = np.random.default_rng(i)
    r = 4.0 / np.maximum(np.cos(ANGLES), 0.3) + rng.normal(0, 0.005, N)
    for b in (mover_beam, person_beam):
        if b is not None:
            r[b - 2:b + 3] = 2.0
    r[10] = 0.0  # a dead beam: no return, never a window
    return Scan(r, A0, INC, 0.05, 29.0, stamp=100.0 + 0.1 * i, frame_id="laser", seq=i)


def _write(path, labelled: bool, n: int = 30, mover: bool = True, annotated=lambda i: True):
    person_beam = 90   # straight ahead, inside the region
    with McapLogWriter(path) as w:
        for i in range(n):
            # the mover walks across the right half, outside the region
            s = _scan(i, 20 + i if mover else None, person_beam if labelled else None)
            w.write_scan("/scan", s)
            if labelled:
                if i == 0:
                    reg = Region(np.array([[0.0, -1.0], [5.0, -1.0], [5.0, 1.0], [0.0, 1.0]]))
                    w.write(REGION_TOPIC, POLYGON_STAMPED, reg.to_message(rc.stamp_to_ros(s.stamp)),
                            s.stamp)
                if annotated(i):
                    ann = Annotations(i, {"person": np.array([[2.1, ANGLES[person_beam]]]),
                                          "wheelchair": np.zeros((0, 2)), "walker": np.zeros((0, 2))})
                    w.write_annotations(s.stamp, "laser", ann)
    return person_beam


def test_labelled_recording_keeps_region_and_static_background(tmp_path):
    path = tmp_path / "real.mcap"
    _write(path, labelled=True)
    cfg = DetectorConfig()
    rw = recording_windows(path, cfg)
    counts = rw.counts[str(path)]
    # person windows: the 5 beams of the person in each of the 30 scans
    assert (rw.labels == cfg.classes.index("person") + 1).sum() == 5 * 30
    assert rw.in_region[rw.labels > 0].all()
    # the mover (5 beams) and the wall beams within 0.6 m of it are never kept as background
    assert counts["static_background"] < 30 * (N - 1 - 5 - 5)
    assert counts["static_background"] > 30 * (N - 1 - 5 - 5 - 40)
    # no kept background window lies on the mover: every kept window outside the region is
    # centred on the wall (its centre sample is ~0 and the wall is 4 m+ away)
    assert (rw.labels[~rw.in_region] == 0).all()
    assert rw.windows.shape[1] == cfg.cutout.n_samples


def test_unlabelled_recording_gives_background_only(tmp_path):
    path = tmp_path / "unlabelled.mcap"
    _write(path, labelled=False)
    rw = recording_windows(path, DetectorConfig())
    assert (rw.labels == 0).all() and not rw.in_region.any()
    assert rw.counts[str(path)]["region"] == 0


def test_static_model_flags_movers():
    scans = [_scan(i, 20 + i, None) for i in range(30)]
    model = static_model(scans, 0.08, 0.5, "test")
    s = scans[12]
    static = model.is_static(s)
    mover = 20 + 12
    assert not static[mover - 2:mover + 3].any()
    assert static[120:170].all()
    assert not static[10]  # the dead beam


def test_static_model_refuses_mixed_geometry():
    a = _scan(0, None, None)
    b = Scan(np.ones(N + 1), A0, INC)
    with pytest.raises(ValueError, match="another geometry"):
        static_model([a, b], 0.08, 0.5, "mixed.mcap")


def test_labelled_file_without_region_is_refused(tmp_path):
    path = tmp_path / "noregion.mcap"
    with McapLogWriter(path) as w:
        for i in range(3):
            s = _scan(i, None, 90)
            w.write_scan("/scan", s)
            w.write_annotations(s.stamp, "laser", Annotations(i, {"person": np.array([[2.1, 0.0]])}))
    with pytest.raises(ValueError, match="region"):
        recording_windows(path, DetectorConfig())


def test_real_training_files_yield_persons_and_background(realdata):
    cfg = DetectorConfig()
    rw = recording_windows(realdata / "labelled" / "leigh_walking_person_2.mcap", cfg)
    person = cfg.classes.index("person") + 1
    assert (rw.labels == person).sum() > 500
    assert (rw.labels == 0).sum() > 10 * (rw.labels == person).sum()
    assert set(np.unique(rw.labels)) == {0, person}


def _set(value: float, n_fg: int, n_bg: int):
    from drow_detect.training import WindowSet
    n = n_fg + n_bg
    w = np.full((n, 48), value, np.float32)
    w[:, 0] = np.arange(n)  # which window it is, in sample 0 (flips move it to sample 47)
    labels = np.r_[np.full(n_fg, 3), np.zeros(n_bg)].astype(np.int64)
    return WindowSet(w, labels, np.zeros((n, 2), np.float32), 1)


def test_sampler_mixes_real_windows_and_hard_negatives():
    from drow_detect.train_config import RealDataConfig, TrainConfig
    from drow_detect.training import BatchSampler
    cfg = TrainConfig(batch_size=1000, object_fraction=0.3, flip=False, target_noise=0.0,
                      real=RealDataConfig(share=0.2, hard_negative_share=0.5))
    sim, real = _set(0.1, 50, 500), _set(0.9, 20, 400)
    sampler = BatchSampler(sim, cfg, np.random.default_rng(0), real)
    win, lab, _ = sampler.sample()
    is_real = win[:, 1].numpy() == np.float32(0.9)
    assert is_real.sum() == round(300 * 0.2) + round(700 * 0.2)
    assert (lab.numpy()[is_real] > 0).sum() == 60
    # hard negatives: only real background window 7 has weight, so 70 of its 140 draws are it
    weights = np.zeros(400)
    weights[7] = 1.0
    sampler.set_hard_weights(weights)
    counts = []
    for _ in range(5):
        win, lab, _ = sampler.sample()
        real_bg = (win[:, 1].numpy() == np.float32(0.9)) & (lab.numpy() == 0)
        counts.append(int((win[real_bg, 0].numpy() == 20 + 7).sum()))
    assert all(c >= 70 for c in counts) and np.mean(counts) < 75
    with pytest.raises(ValueError, match="hard-negative weights"):
        sampler.set_hard_weights(np.ones(3))


def test_a_region_log_is_refused_as_whole_scan_training_data(tmp_path):
    from drow_detect.training import build_windows
    path = tmp_path / "real.mcap"
    _write(path, labelled=True, n=3)
    with pytest.raises(ValueError, match="real.files"):
        build_windows([path], DetectorConfig())


def test_an_unannotated_scan_of_a_labelled_file_gives_static_background_only(tmp_path):
    path = tmp_path / "gap.mcap"
    _write(path, labelled=True, n=20, mover=False, annotated=lambda i: i < 10)
    rw = recording_windows(path, DetectorConfig())
    # the person is labelled in the 10 annotated scans only, never from the unannotated ones
    # (standing still through the whole log, it reads as static structure there: the module
    # doc's limitation)
    assert (rw.labels > 0).sum() == 5 * 10
    assert rw.in_region.sum() == 10 * rw.counts[str(path)]["region"] // 10


def _write_two_lasers(path, odometry: list[tuple[float, float, float]] | None = None, n: int = 20):
    """A log with two LaserScan topics (a wall, and the second laser 1 m nearer), and odometry."""
    with McapLogWriter(path) as w:
        for i in range(n):
            s = _scan(i, None, None)
            w.write_scan("/front", s)
            near = Scan(s.ranges - 1.0, A0, INC, 0.05, 29.0, stamp=s.stamp, frame_id="laser2",
                        seq=i)
            w.write_scan("/back", near)
            if odometry is not None:
                w.write_odometry("/odom", s.stamp, *odometry[i % len(odometry)])


def test_a_log_with_several_lasers_reads_the_named_topic(tmp_path):
    path = tmp_path / "two.mcap"
    _write_two_lasers(path, odometry=[(1.0, 2.0, 0.3)])  # odometry that stands still
    with pytest.raises(ValueError, match="choose a LaserScan topic"):
        recording_windows(path, DetectorConfig())
    front = recording_windows(path, DetectorConfig(), topic="/front")
    back = recording_windows(path, DetectorConfig(), topic="/back")
    assert front.n_scans == back.n_scans == 20
    # the two lasers see the wall at different depths: the windows differ
    assert not np.allclose(front.windows[:100], back.windows[:100])


def test_a_moving_robot_is_refused_by_name(tmp_path):
    path = tmp_path / "moving.mcap"
    _write_two_lasers(path, odometry=[(0.1 * i, 0.0, 0.0) for i in range(20)])
    with pytest.raises(ValueError, match=r"moving.mcap: the robot moves \(/odom: 1.90 m"):
        recording_windows(path, DetectorConfig(), topic="/front")


def test_real_topics_must_name_a_configured_file():
    from pydantic import ValidationError

    from drow_detect.train_config import RealDataConfig
    ok = RealDataConfig(files=("a.mcap",), topics={"a.mcap": "/scan"})
    assert ok.topics == {"a.mcap": "/scan"}
    with pytest.raises(ValidationError, match="b.mcap"):
        RealDataConfig(files=("a.mcap",), topics={"b.mcap": "/scan"})


def test_fragments_keep_the_centre_and_read_far_elsewhere():
    from drow_detect.training import fragment_windows
    rng = np.random.default_rng(3)
    win = np.full((400, 1, 48), -0.25, np.float32)
    out = fragment_windows(win.copy(), rng)
    blank = out[:, 0] == 1.0
    assert set(np.unique(out)) <= {np.float32(-0.25), np.float32(1.0)}
    assert not blank[:, 23:25].any()                      # the window's own beam stays
    assert blank.any(axis=1).all()                        # every window lost something
    isolated = blank[:, 0] & blank[:, -1] & (blank.sum(axis=1) >= 48 - 17)
    assert 0.35 < isolated.mean() < 0.65                  # about half: an isolated fragment
    kept = (~blank).sum(axis=1)
    assert kept.min() >= 3                                # at least the centre run of 3


def test_sampler_puts_the_train_data_windows_first():
    from drow_detect.train_config import RealDataConfig, TrainConfig
    from drow_detect.training import BatchSampler
    cfg = TrainConfig(batch_size=1000, object_fraction=0.3, flip=True, target_noise=0.0,
                      real=RealDataConfig(share=0.2, hard_negative_share=0.0))
    sampler = BatchSampler(_set(0.1, 50, 500), cfg, np.random.default_rng(0), _set(0.9, 20, 400))
    win = sampler.sample()[0].numpy()
    n = sampler.n_from_train_data
    assert n == 1000 - (60 + 140)                          # a fifth of 300 objects and 700 others
    assert (win[:n, 24] == np.float32(0.1)).all() and (win[n:, 24] == np.float32(0.9)).all()
    alone = BatchSampler(_set(0.1, 50, 500), cfg, np.random.default_rng(0))
    assert alone.n_from_train_data == 1000


def test_sampler_fragments_only_real_background():
    from drow_detect.train_config import RealDataConfig, TrainConfig
    from drow_detect.training import BatchSampler
    cfg = TrainConfig(batch_size=1000, object_fraction=0.3, flip=False, target_noise=0.0,
                      real=RealDataConfig(share=0.2, hard_negative_share=0.0, fragment_share=1.0))
    sim, real = _set(0.1, 50, 500), _set(0.9, 20, 400)
    win, lab, _ = BatchSampler(sim, cfg, np.random.default_rng(0), real).sample()
    w, lab = win.numpy(), lab.numpy()
    cut = (w[:, 1:] == 1.0).any(axis=1)                  # sample 0 holds the window index
    is_real = w[:, 24] == np.float32(0.9)                 # the centre is never cut
    assert cut[is_real & (lab == 0)].all()                # every real background window cut
    assert not cut[~is_real].any() and not cut[is_real & (lab > 0)].any()
    with pytest.raises(ValueError):
        RealDataConfig(fragment_share=1.5)


def test_a_decimated_scan_is_every_kth_beam_of_the_same_geometry():
    s = _scan(0, None, 90)
    for k, phase in ((2, 0), (3, 1), (3, 2)):
        d = s.decimated(k, phase)
        np.testing.assert_array_equal(d.ranges, s.ranges[phase::k])
        np.testing.assert_allclose(d.angles, s.angles[phase::k], atol=1e-12)
        assert d.angle_increment == pytest.approx(k * INC)
    with pytest.raises(ValueError, match="phase"):
        s.decimated(2, 2)


def test_decimation_adds_the_same_scans_as_coarser_lasers_see_them(tmp_path):
    """decimate=(2,): each scan enters again at every other beam, the phase alternating with
    the scan, so the person's 5 beams (88-92) give 3 windows at phase 0 and 2 at phase 1."""
    path = tmp_path / "real.mcap"
    _write(path, labelled=True)
    cfg = DetectorConfig()
    person = cfg.classes.index("person") + 1
    plain = recording_windows(path, cfg)
    both = recording_windows(path, cfg, decimate=(2,))
    assert (both.labels == person).sum() == 5 * 30 + 15 * 3 + 15 * 2
    assert both.in_region[both.labels > 0].all() and (both.labels[~both.in_region] == 0).all()
    bg, bg2 = (plain.counts[str(path)]["static_background"],
               both.counts[str(path)]["static_background"])
    assert 1.4 * bg < bg2 < 1.6 * bg  # about half as many beams again
    # the first scan's decimated person windows are the cutouts of its phase-0 half
    first = _scan(0, 20, 90).decimated(2, 0)
    want = scan_cutouts(first, cfg.cutout)[[44, 45, 46]]  # beams 88, 90, 92
    got = both.windows[len(plain.windows):][both.labels[len(plain.windows):] == person][:3]
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_a_decimated_static_model_holds_the_beams_of_the_decimated_scan():
    scans = [_scan(i, None, None) for i in range(5)]
    model = static_model(scans, 0.08, 0.5, "test")
    for k, phase in ((2, 1), (3, 2)):
        d = model.decimated(k, phase)
        np.testing.assert_array_equal(d.depth, model.depth[phase::k])
        np.testing.assert_array_equal(d.is_static(scans[0].decimated(k, phase)),
                                      model.is_static(scans[0])[phase::k])
    neg = Scan(scans[0].ranges, math.radians(90.0), -INC, 0.05, 29.0, time_increment=1e-4)
    d = neg.decimated(3, 1)  # a negative increment (the MiR lasers) and the beam times
    np.testing.assert_allclose(d.angles, neg.angles[1::3], atol=1e-12)
    assert d.angle_increment == pytest.approx(-3 * INC) and d.time_increment == pytest.approx(3e-4)
    # the stamp is the new beam 0's: original beam 1, one time_increment after the scan's stamp
    timed = neg.replace(stamp=5.0)
    assert timed.decimated(3, 1).stamp == pytest.approx(5.0 + 1e-4, abs=1e-12)
    assert timed.decimated(3, 0).stamp == 5.0

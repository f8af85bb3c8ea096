"""Extra lasers in the simulator (`lasers:`): topics, geometry, mounts, frames, refusals.

The frame check: in an area without agents every return comes from the static world, so each
laser's returns, moved with the mount /tf_static gives for the scan's frame_id and the robot's
true pose, must lie on the world's surfaces; moved with the other laser's mount they must not.
The single-laser output is pinned by a digest of every message (topic, type, log time, bytes)
recorded from the code before extra lasers existed.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from drow_detect.data.mcap_io import McapLog
from drow_detect.yaml_config import ConfigError, config_from_mapping
from evaluation.sim.cli import main
from evaluation.sim.config import SimConfig, load_sim_config
from evaluation.sim.simulator import Recording

REPO = Path(__file__).resolve().parents[2]
TWO = REPO / "config" / "sim_two_lasers.yaml"
# `drow-sim --split val --seed 3 --scans 40 --format mcap` with config/sim.yaml, before `lasers`;
# taken again when /ground_truth/objects gained the objects' returns and the unlabelled objects
# in view (every other topic's messages unchanged, checked against the previous commit)
SINGLE_LASER_DIGEST = "4ad543fa97abc05b32ad825989897501e87072924503b0133d420a2afb546388"


def _sim(tmp_path: Path, cfg: Path, scans: int, split: str = "val", seed: int = 3) -> Path:
    assert main(["--out", str(tmp_path), "--split", split, "--scans", str(scans), "--seed",
                 str(seed), "--format", "mcap", "--config", str(cfg), "--quiet"]) == 0
    return tmp_path / split / f"sim-{split}-{seed}-0.mcap"


def _two_lasers(tmp_path: Path, **changes) -> Path:
    """config/sim_two_lasers.yaml with `changes` (section -> dict merged into it)."""
    data = yaml.safe_load(TWO.read_text())
    for key, value in changes.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _message_digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            h.update(f"{channel.topic}|{schema.name}|{msg.log_time}|{msg.publish_time}|"
                     f"{len(msg.data)}|".encode())
            h.update(msg.data)
    return h.hexdigest()


def test_single_laser_output_is_unchanged(tmp_path):
    assert load_sim_config(REPO / "config" / "sim.yaml").lasers == ()
    assert _message_digest(_sim(tmp_path, REPO / "config" / "sim.yaml", 40)) == SINGLE_LASER_DIGEST


def test_two_laser_log_topics_geometry_frames_and_mounts(tmp_path):
    log = McapLog(_sim(tmp_path, TWO, 30))
    counts = {t: i.count for t, i in log.topics().items()}
    assert counts["/scan"] == 30 and counts["/scan_back"] == 29  # the back one starts 39 ms later
    assert counts["/odom"] == counts["/tf"] == 59 and counts["/ground_truth/objects"] == 30
    front, back = list(log.scans("/scan")), list(log.scans("/scan_back"))
    for scans, frame in ((front, "laser"), (back, "back_laser")):
        assert {(s.frame_id, s.n_beams) for s in scans} == {(frame, 541)}
        assert scans[0].angle_min == pytest.approx(math.radians(135.0))
        assert scans[0].angle_increment == pytest.approx(math.radians(-0.5))
        assert scans[0].range_max == pytest.approx(29.0)
        assert np.diff([s.stamp for s in scans]).mean() == pytest.approx(1 / 12.7, rel=0.02)
    lag = np.array([b.stamp for b in back]) - np.array([f.stamp for f in front[:29]])
    assert np.all(np.abs(lag - 0.0394) < 0.015)  # interleaved: half a period apart
    mounts = {(p.parent, p.child): (p.x, p.y, p.phi) for p in log.transforms(["/tf_static"])}
    assert set(mounts) == {("base_link", "laser"), ("base_link", "back_laser")}
    assert mounts["base_link", "laser"] == pytest.approx((0.43, 0.24, math.radians(45.0)))
    assert mounts["base_link", "back_laser"] == pytest.approx((-0.35, -0.24, math.radians(-135.0)))
    gt = list(log.ground_truth())  # the main laser's: per /scan scan, in its frame
    assert [st for st, _, _ in gt] == pytest.approx([s.stamp for s in front], abs=1e-9)
    assert {frame for _, frame, _ in gt} == {"laser"}


SIDE = {"topic": "/side", "frame_id": "side", "mount_x": 0.0, "mount_y": 0.3, "mount_yaw_deg": 90.0,
        "n_beams": 181, "angle_min_deg": -90.0, "angle_increment_deg": 1.0, "rate_hz": 25.4}


def test_extra_laser_overrides_rate_and_odometry(tmp_path):
    cfg = _two_lasers(tmp_path, lasers=[{**SIDE, "offset_s": 0.0197}])
    log = McapLog(_sim(tmp_path, cfg, 20))
    side = list(log.scans("/side"))
    assert len(side) == 38  # 25.4 Hz from t = 0.0197 s to before the 20th front scan (1.496 s)
    s = side[0]
    assert (s.frame_id, s.n_beams) == ("side", 181)
    assert (s.angle_min, s.angle_increment) == pytest.approx((-math.pi / 2, math.radians(1.0)))
    assert s.range_max == pytest.approx(29.0)  # not set: the main laser's
    stamps = sorted([s.stamp for s in side] + [s.stamp for s in log.scans("/scan")])
    odom = [p.stamp for p in log.odometry("/odom")]
    assert odom == pytest.approx(stamps, abs=1e-9)  # odometry with every scan of any laser


def test_coinciding_scans_keep_odometry_in_stamp_order(tmp_path):
    cfg = _two_lasers(tmp_path, lasers=[{**SIDE, "offset_s": 0.0}])  # every 2nd scan with /scan's
    log = McapLog(_sim(tmp_path, cfg, 20))
    stamps = {s.stamp for t in ("/scan", "/side") for s in log.scans(t)}
    odom = [p.stamp for p in log.odometry("/odom")]
    assert np.all(np.diff(odom) > 0) and set(odom) <= stamps and len(odom) >= 0.7 * len(stamps)


def _distance_to_surfaces(p: np.ndarray, circles: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance of each point (n, 2) to the nearest circle outline or segment."""
    a, d = segments[None, :, :2], segments[None, :, 2:] - segments[None, :, :2]
    t = np.clip(((p[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0.0, 1.0)
    seg = np.hypot(*(p[:, None] - a - t[..., None] * d).transpose(2, 0, 1)).min(axis=1)
    if not len(circles):
        return seg
    circ = np.abs(np.hypot(*(p[:, None] - circles[None, :, :2]).transpose(2, 0, 1))
                  - circles[None, :, 2]).min(axis=1)
    return np.minimum(seg, circ)


def _world_points(scan, base, mount) -> tuple[np.ndarray, np.ndarray]:
    """(every 3rd return moved into the area frame, its range) of `scan` from a laser at `mount`
    on a base at the true pose `base`."""
    r = np.asarray(scan.ranges)
    ok = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
    ang = scan.angle_min + np.arange(r.size) * scan.angle_increment
    x, y, yaw = base
    mx, my, myaw = mount
    lx, ly = x + math.cos(yaw) * mx - math.sin(yaw) * my, y + math.sin(yaw) * mx + math.cos(yaw) * my
    a = yaw + myaw + ang[ok]
    return np.stack([lx + r[ok] * np.cos(a), ly + r[ok] * np.sin(a)], axis=1)[::3], r[ok][::3]


def test_each_laser_sees_the_static_world_through_its_own_mount(tmp_path):
    nobody = {c: {**yaml.safe_load(TWO.read_text())["agents"][c], "count": [0, 0]}
              for c in ("wheelchair", "walker", "person")}
    cfg = _two_lasers(tmp_path, agents=nobody)
    log = McapLog(_sim(tmp_path, cfg, 40, split="train", seed=2))
    mounts = {p.child: (p.x, p.y, p.phi) for p in log.transforms(["/tf_static"])}
    rec = Recording(load_sim_config(cfg), "train", 2)  # the same recording: its true poses
    true_base = {}
    for f in rec.frames(40):
        true_base[f.scan.stamp] = f.base_pose
        true_base.update({e.scan.stamp: e.base_pose for e in f.extra_scans})
    assert rec.agents.n == 0
    stamps = np.array(sorted(true_base))
    swap = {"laser": "back_laser", "back_laser": "laser"}
    for topic in ("/scan", "/scan_back"):
        on = {}
        for which in ("own", "other"):
            pts, ranges = [], []
            for scan in log.scans(topic):
                base = true_base[stamps[np.argmin(np.abs(stamps - scan.stamp))]]
                frame = scan.frame_id if which == "own" else swap[scan.frame_id]
                p, r = _world_points(scan, base, mounts[frame])
                pts.append(p)
                ranges.append(r)
            d = _distance_to_surfaces(np.concatenate(pts), rec.world.circles, rec.world.segments)
            on[which] = np.mean(d < 0.05 + 0.02 * np.concatenate(ranges))  # ~3 sigma(r) + 2 cm
        # measured (train 2, 40 scans): 0.973 (/scan) and 0.997 (/scan_back) of the returns on a
        # surface with their own mount, 0.022 and 0.017 with the other laser's (seeds val 3, test
        # 1, val 7: own 0.944-0.991, other 0.066-0.155; the rest are mixed pixels at edges)
        assert on["own"] > 0.85 and on["other"] < 0.4, (topic, on)


def test_drow_format_refuses_extra_lasers(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--split", "val", "--scans", "5", "--seed", "1",
                 "--config", str(TWO), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "lasers" in err and "--format mcap" in err
    assert not (tmp_path / "val").exists()


LASER = {"topic": "/b", "frame_id": "b", "mount_x": 0.0, "mount_y": 0.0, "mount_yaw_deg": 180.0}


@pytest.mark.parametrize("lasers, key", [
    ([{**LASER, "topic": "/scan"}], "lasers.0"),
    ([{**LASER, "frame_id": "laser"}], "frame_id"),
    ([LASER, {**LASER, "topic": "/c"}], "lasers.1.frame_id"),
    ([{**LASER, "rate_hz": 0.0}], "lasers.0.rate_hz"),
    ([{**LASER, "offset_s": -0.01}], "lasers.0.offset_s"),
    ([{k: v for k, v in LASER.items() if k != "mount_yaw_deg"}], "lasers.0.mount_yaw_deg"),
    ([{**LASER, "n_beams": 1000}], "lasers.0"),  # 1000 beams at the sensor's 0.5 deg > 360 deg
    ([{**LASER, "beams": 10}], "lasers.0.beams"),
])
def test_bad_laser_entries_are_refused_naming_the_key(lasers, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config_from_mapping(SimConfig, {"lasers": lasers}, "sim.yaml")

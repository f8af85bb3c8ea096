"""Mount estimation by scan matching: synthetic rooms ray-cast with NumPy, drow-mount end to end,
and the real MiR recording against the mir_robot URDF's nominal scanner poses."""

import math

import numpy as np
import pytest
import yaml

from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.odometry import OdometryTrack
from drow_detect.poses import compose, relative, transform_points
from fusion.mount_cli import main as mount_main
from fusion.mount_estimate import MountEstimateError, estimate_mount, pair_scans, read_log
from tests.fusion.room import cast, robot_path

# MiR-like lasers: front-left corner facing 45 deg with a negative increment (as the real MiR
# publishes), back-right corner facing -135 deg with a positive one; 270 deg fields of view.
FRONT = (0.43, 0.24, math.radians(45.0))
BACK = (-0.35, -0.24, math.radians(-135.0))
FRONT_GEOM = (math.radians(135.0), math.radians(-0.5), 541)
BACK_GEOM = (math.radians(-135.0), math.radians(0.5), 541)


def record(n, front_geom=FRONT_GEOM, back_geom=BACK_GEOM, front=FRONT, back=BACK, seed=0,
           moving=True):
    """Front and back scans at ~12.7 Hz, the back 31 ms after the front, and the odometry."""
    rng = np.random.default_rng(seed)
    path = robot_path if moving else (lambda t: (-0.5, 0.2, 0.3))
    fronts, backs = [], []
    for k in range(n):
        tf, tb = 0.0787 * k, 0.0787 * k + 0.031
        fronts.append(cast(compose(path(tf), front), front_geom, rng, tf, "front"))
        backs.append(cast(compose(path(tb), back), back_geom, rng, tb, "back"))
    stamps = np.arange(-0.1, 0.0787 * n + 0.2, 0.02)
    return fronts, backs, OdometryTrack(stamps, [path(t) for t in stamps], "synthetic")


def _close(a, b, m=0.03, deg=1.0):
    return (math.hypot(a[0] - b[0], a[1] - b[1]) < m
            and abs(math.degrees(math.remainder(a[2] - b[2], 2 * math.pi))) < deg)


def test_recovers_the_mount_of_a_laser_facing_backwards_from_a_guess_90_deg_off():
    fronts, backs, odom = record(40)
    sel = pair_scans(fronts, backs, odom, FRONT, n_pairs=15)
    assert len(sel.pairs) == 15 and sel.candidates == 40
    truth = relative(FRONT, BACK)
    guess = (0.0, 0.0, truth[2] + math.pi / 2)
    est = estimate_mount(sel.pairs, guess, FRONT)
    assert _close(est.relative, truth, 0.02, 0.5), (est.relative, truth)
    assert _close(est.mount, BACK, 0.02, 0.5), (est.mount, BACK)
    assert est.rms_m < 0.03 and est.inlier_fraction > 0.2 and est.conflict_fraction < 0.05
    assert est.pairs_used == 15
    assert all(0 < s < 0.02 for s in est.spread[:2]) and 0 < est.spread[2] < math.radians(0.5)


def test_motion_between_the_stamps_is_compensated_and_fast_turns_are_dropped():
    """The reference points moved by a pair's motion are where the reference laser at the
    laser's stamp sees them (computed here through the world frame)."""
    fronts, backs, odom = record(12)
    sel = pair_scans(fronts, backs, odom, FRONT, n_pairs=12)
    for pair in sel.pairs:
        pts = pair.reference.points()
        world = transform_points(compose(odom.at(pair.reference.stamp), FRONT), pts)
        seen = transform_points(relative(compose(odom.at(pair.laser.stamp), FRONT),
                                         (0.0, 0.0, 0.0)), world)
        np.testing.assert_allclose(transform_points(pair.motion, pts), seen, atol=1e-9)
        assert pair.dt == pytest.approx(-0.031, abs=1e-9)
    t = np.arange(-0.1, 1.5, 0.02)
    spinning = OdometryTrack(t, [(0.0, 0.0, 2.0 * ti) for ti in t], "spin")  # 3.6 deg / 31 ms
    with pytest.raises(MountEstimateError, match="moved more than"):
        pair_scans(fronts, backs, spinning, FRONT)


def test_lasers_with_no_common_view_are_refused():
    """A 90 deg reference facing forward and a 90 deg laser facing backward see disjoint walls."""
    narrow_front = (math.radians(-45.0), math.radians(0.5), 181)
    narrow_back = (math.radians(45.0), math.radians(-0.5), 181)
    front = (0.43, 0.0, 0.0)
    fronts, backs, _ = record(20, narrow_front, narrow_back, front, (-0.35, 0.0, math.pi),
                              moving=False)
    sel = pair_scans(fronts, backs, None, front, n_pairs=10)
    with pytest.raises(MountEstimateError, match="overlap"):
        estimate_mount(sel.pairs, (0.0, 0.0, 0.0), front)


def test_a_corridor_that_fixes_one_direction_only_is_refused():
    """Two long parallel walls: the mount's position along them cannot be seen."""
    corridor = np.array([(-60, -1.2, 60, -1.2), (-60, 1.3, 60, 1.3)], dtype=np.float64)
    rng = np.random.default_rng(0)
    fronts = [cast(FRONT, FRONT_GEOM, rng, 0.0787 * k, "f", segments=corridor)
              for k in range(8)]
    backs = [cast(BACK, BACK_GEOM, rng, 0.0787 * k + 0.03, "b", segments=corridor)
             for k in range(8)]
    sel = pair_scans(fronts, backs, None, FRONT, n_pairs=8)
    with pytest.raises(MountEstimateError, match="one direction only"):
        estimate_mount(sel.pairs, relative(FRONT, BACK), FRONT)


def _write_log(path, n=20, odometry=True):
    fronts, backs, _ = record(n, moving=False, seed=3)
    with McapLogWriter(path) as w:
        for f, b in zip(fronts, backs):
            if odometry:
                w.write_tf(f.stamp, "odom", "base_footprint", -0.5, 0.2, 0.3)
            w.write_scan("/front_scan", f)
            w.write_scan("/back_scan", b)
    return path


def test_command_prints_a_yaml_snippet_with_the_mount(tmp_path, capsys):
    log = _write_log(tmp_path / "two.mcap")
    rc = mount_main([str(log), "--reference", "/front_scan", "--laser", "/back_scan",
                     "--reference-mount", *map(str, FRONT), "--guess", "0", "0", "1.5",
                     "--pairs", "8", "-q"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    entries = yaml.safe_load(out)
    assert [e["topic"] for e in entries] == ["/front_scan", "/back_scan"]
    assert entries[0]["mount"] == pytest.approx(list(FRONT), abs=1e-4)
    assert _close(entries[1]["mount"], BACK, 0.02, 0.5), entries[1]
    assert "RMS" in out and "spread" in out and "/tf odom -> base_footprint" in out


def test_command_errors_are_one_line_with_exit_2(tmp_path, capsys):
    log = _write_log(tmp_path / "two.mcap", n=6)
    assert mount_main([str(log), "--reference", "/front_scan", "--laser", "/side", "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("drow-mount: error:") and "'/side'" in err and "\n" not in err
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    assert mount_main([str(cut), "--reference", "/front_scan", "--laser", "/back_scan",
                       "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("drow-mount: error:") and "cut.mcap" in err[-1]
    assert mount_main([str(tmp_path / "none.mcap"), "--reference", "a", "--laser", "b"]) == 2
    assert "no such MCAP file" in capsys.readouterr().err


# The nominal scanner poses of a MiR 100 in base_link (= base_footprint) from the public
# mir_robot package's URDF (mir_description/urdf/include/mir_100_v1.urdf.xacro).
MIR_FRONT = (0.4288, 0.2358, 0.25 * math.pi)
MIR_BACK = (-0.3548, -0.2352, -0.75 * math.pi)


def test_real_mir_back_scanner_matches_the_urdf_pose(realdata):
    """The estimate on the real recording is within 3 cm / 1.5 deg of the URDF's nominal
    relative pose (it comes out 1.7 cm / 0.5 deg away, and the scans agree better with it:
    the URDF's values were read off the meshes, not calibrated)."""
    scans = read_log(realdata / "mir_two_scanners.mcap", "front_laser_link", "back_laser_link")
    assert scans.odometry is not None
    sel = pair_scans(scans.reference, scans.laser, scans.odometry, MIR_FRONT, n_pairs=30)
    est = estimate_mount(sel.pairs, (0.0, 0.0, 0.0), MIR_FRONT)
    nominal = relative(MIR_FRONT, MIR_BACK)
    assert _close(est.relative, nominal, 0.03, 1.5), (est.relative, nominal)
    assert _close(est.mount, MIR_BACK, 0.03, 1.5)
    assert est.rms_m < 0.03 and est.inlier_fraction > 0.25 and est.conflict_fraction < 0.05

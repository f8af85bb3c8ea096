"""drow-play replays a simulated log at its real rate; drow-node tracks it; a third process
checks that tracks arrive in odom with the documented fields and stable ids. Once with the
mount and odometry from the parameters and /odom, once from /tf_static and /tf as on a robot."""

from __future__ import annotations

import importlib.util
import math

import pytest

from fusion.messages import tracks_dtype
from tests.ros.conftest import BIN

MOUNT = "laser_mounts:=[0.25, 0.0, 0.0]"  # the simulator's laser in base_link
HAVE_TF2 = importlib.util.find_spec("tf2_msgs") is not None


def _play_and_listen(ros, sim_log, *params: str) -> tuple[list[dict], str, str]:
    clouds, _, play_err, node_err = _play_and_listen_all(ros, sim_log, *params)
    return clouds, play_err, node_err


def _play_and_listen_all(ros, sim_log, *params: str) -> tuple[list[dict], list[dict], str, str]:
    """(track clouds, diagnostics, drow-play's stderr, the node's stderr)."""
    node = ros.node(*params)
    listener = ros.side("listen", 26.0)
    play = ros.start(str(BIN / "drow-play"), str(sim_log), "--wait-s", "6")
    _, play_err = play.communicate(timeout=40)
    assert play.returncode == 0, play_err
    seen = ros.result(listener, timeout=40)
    _, node_err = ros.stop(node)
    return seen["clouds"], seen["diagnostics"], play_err, node_err


def _check_tracks(clouds: list[dict], node_err: str) -> None:
    assert len(clouds) >= 60, f"only {len(clouds)} track clouds arrived; node log:\n{node_err}"
    assert {c["frame"] for c in clouds} == {"odom"}
    assert clouds[0]["fields"] == list(tracks_dtype(["wheelchair", "walker", "person"]).names)
    stamps = [c["stamp"] for c in clouds]
    assert stamps == sorted(stamps)
    # stable ids: a track keeps its id from cloud to cloud, moving little between (drow-run
    # gives the same tracks offline, whose largest step on this log is 1.23 m); a busy machine
    # loses scans (best-effort QoS), so two clouds far apart in time allow 2 m/s more (faster
    # than anyone in the simulator) for the time beyond 0.2 s: an id given to another object
    # metres away still fails
    last: dict[int, tuple[float, float]] = {}
    last_stamp = None
    kept = 0
    for c in clouds:
        now = {t["id"]: (t["x"], t["y"]) for t in c["tracks"] if t["id"] >= 0}
        allowed = 1.5 + 2.0 * max(0.0, c["stamp"] - (last_stamp or c["stamp"]) - 0.2)
        for tid, (x, y) in now.items():
            if tid in last:
                step = math.dist(last[tid], (x, y))
                assert step < allowed, f"track {tid} jumped {step:.2f} m (allowed {allowed:.2f})"
                kept += 1
        last, last_stamp = now, c["stamp"]
    assert kept >= 100, f"only {kept} id continuations"
    assert max(len(c["tracks"]) for c in clouds) >= 2


def test_play_node_listener(ros, sim_log) -> None:
    clouds, play_err, node_err = _play_and_listen(ros, sim_log, MOUNT)
    if HAVE_TF2:
        assert "not published" not in play_err  # /tf and /tf_static too
    else:
        assert "not published" in play_err and "tf2_msgs" in play_err
    _check_tracks(clouds, node_err)


@pytest.mark.skipif(not HAVE_TF2, reason="tf2_msgs is not built: python tools/build_tf2_msgs.py")
def test_mounts_and_odometry_from_tf(ros, sim_log) -> None:
    clouds, _, node_err = _play_and_listen(ros, sim_log, "mounts_from:=tf",
                                           "odometry_source:=tf", "base_frame:=base_link")
    assert "/scan: mount from TF (laser in base_link): x 0.250 m, y 0.000 m" in node_err
    _check_tracks(clouds, node_err)


@pytest.mark.skipif(not HAVE_TF2, reason="tf2_msgs is not built: python tools/build_tf2_msgs.py")
def test_two_lasers_live_with_their_mounts_from_tf(ros, tmp_path) -> None:
    """The simulator's two-laser robot (config/sim_two_lasers.yaml: a front-left and a back-right
    scanner, each mount on /tf_static): both lasers' scans reach the one tracker."""
    import subprocess

    from tests.conftest import REPO

    subprocess.run([str(BIN / "drow-sim"), "--out", str(tmp_path), "--split", "test", "--scans",
                    "120", "--seed", "3", "--format", "mcap", "--config",
                    str(REPO / "config" / "sim_two_lasers.yaml")], check=True, capture_output=True,
                   cwd=REPO)
    (log,) = sorted(tmp_path.rglob("*.mcap"))
    clouds, diags, _, node_err = _play_and_listen_all(
        ros, log, "mounts_from:=tf", "odometry_source:=tf", "laser_topics:=[/scan, /scan_back]",
        "diagnostics_period_s:=0.5")
    assert "/scan: mount from TF (laser in base_link): x 0.430 m, y 0.240 m" in node_err
    assert "/scan_back: mount from TF (back_laser in base_link): x -0.350 m, y -0.240 m" in node_err
    last = diags[-1]
    # both lasers' scans reach the one tracker, each counted per laser (a busy machine loses or
    # supersedes some: best-effort sensor QoS, newest wins; so no total is asserted)
    front, back = int(last["received/scan"]), int(last["received/scan_back"])
    assert front >= 40 and back >= 40, last
    assert int(last["tracked/scan"]) >= 20 and int(last["tracked/scan_back"]) >= 20, last
    assert int(last.get("no_mount", 0)) == 0 and int(last.get("late", 0)) <= 2
    assert int(last["heap_trims"]) >= 1, last  # ~9 s of scans: trims between them, or overdue
    _check_tracks(clouds, node_err)

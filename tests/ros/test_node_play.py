"""drow-play replays a simulated log at its real rate; drow-node tracks it; a third process
checks that tracks arrive in odom with the documented fields and stable ids."""

from __future__ import annotations

import math

from fusion.messages import tracks_dtype
from tests.ros.conftest import BIN

MOUNT = "laser_mounts:=[0.25, 0.0, 0.0]"  # the simulator's laser in base_link


def test_play_node_listener(ros, sim_log) -> None:
    node = ros.node(MOUNT)
    listener = ros.side("listen", 26.0)
    play = ros.start(str(BIN / "drow-play"), str(sim_log), "--wait-s", "6")
    out, err = play.communicate(timeout=40)
    assert play.returncode == 0, err
    assert "not published" in err and "tf2_msgs" in err  # /tf and /tf_static: no wheel
    seen = ros.result(listener, timeout=40)
    node_out, node_err = ros.stop(node)
    clouds = seen["clouds"]
    assert len(clouds) >= 60, f"only {len(clouds)} track clouds arrived; node log:\n{node_err}"
    assert {c["frame"] for c in clouds} == {"odom"}
    assert clouds[0]["fields"] == list(tracks_dtype(["wheelchair", "walker", "person"]).names)
    stamps = [c["stamp"] for c in clouds]
    assert stamps == sorted(stamps)
    # stable ids: a track keeps its id from cloud to cloud, moving little between (drow-run
    # gives the same tracks offline, whose largest step on this log is 1.23 m)
    last: dict[int, tuple[float, float]] = {}
    kept = 0
    for c in clouds:
        now = {t["id"]: (t["x"], t["y"]) for t in c["tracks"] if t["id"] >= 0}
        for tid, (x, y) in now.items():
            if tid in last:
                assert math.dist(last[tid], (x, y)) < 1.5, f"track {tid} jumped"
                kept += 1
        last = now
    assert kept >= 100, f"only {kept} id continuations"
    assert max(len(c["tracks"]) for c in clouds) >= 2

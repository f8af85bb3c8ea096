"""drow-play --clock --loop into a node with use_sim_time: each time the log starts again its
clock and stamps go back; the node counts the jump, starts a fresh pipeline with the loaded
model and keeps publishing tracks (and its diagnostics on the simulated clock)."""

from __future__ import annotations

import time

from tests.ros.conftest import BIN

MOUNT = "laser_mounts:=[0.25, 0.0, 0.0]"


def test_looped_log_with_sim_time_restarts_the_pipeline_and_goes_on(ros, sim_log) -> None:
    node = ros.node(MOUNT, "use_sim_time:=true", "diagnostics_period_s:=0.5")
    listener = ros.side("listen", 40.0)
    play = ros.start(str(BIN / "drow-play"), str(sim_log), "--clock", "--loop", "--rate", "2",
                     "--wait-s", "6")
    time.sleep(6.0 + 4 * 120 / 13.0 / 2 + 1.0)  # four passes of the 120-scan log at 2x
    _, play_err = ros.stop(play)
    seen = ros.result(listener, timeout=40)
    _, node_err = ros.stop(node)
    stamps = [c["stamp"] for c in seen["clouds"]]
    backs = [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]
    assert len(backs) >= 2, f"stamps never went back: {len(stamps)} clouds; node log:\n{node_err}"
    # between two restarts a whole pass is tracked again, in stamp order (the pass the player
    # was stopped in may have just begun)
    whole = stamps[backs[-2]:backs[-1]]
    assert len(whole) >= 30 and whole == sorted(whole), len(whole)
    assert any(c["tracks"] for c in seen["clouds"][backs[-2]:backs[-1]])
    jumped = [int(d.get("time_jumped_back", 0)) for d in seen["diagnostics"]]
    assert jumped and max(jumped) >= 2, f"diagnostics: {seen['diagnostics'][-1:]}"
    assert "the clock went back" in node_err

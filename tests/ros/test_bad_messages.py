"""A burst of bad scans (NaN-only ranges, a changed beam count): the node logs and counts
them in /diagnostics and keeps publishing tracks after the burst."""

from __future__ import annotations


def test_bad_scan_burst(ros) -> None:
    node = ros.node("odometry_source:=stationary", "diagnostics_period_s:=0.5")
    seen = ros.result(ros.side("bad_burst", 30.0), timeout=60)
    _, node_err = ros.stop(node)
    phases = dict((p, t) for p, t in reversed(seen["phases"]))  # first start of each phase
    after = [s for s in seen["cloud_stamps"] if s > seen["phases"][-1][1]]
    assert len(after) >= 20, f"{len(after)} clouds after the burst; node log:\n{node_err}"
    assert phases["nan"] < phases["beams"]
    last = seen["diagnostics"][-1]
    assert int(last["no_returns"]) == 15
    assert int(last["beam_count_changed"]) == 15
    assert last["level"] == 1  # WARN: bad messages were seen
    assert "no_returns" in node_err and "beam_count_changed" in node_err  # logged
    assert node_err.count("[no_returns") <= 2  # throttled: once per LOG_EVERY_S per kind

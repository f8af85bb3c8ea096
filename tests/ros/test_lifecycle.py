"""The lifecycle: configure, activate, deactivate, cleanup through the node's services; the
subscriptions and publishers exist only while active."""

from __future__ import annotations


def test_lifecycle_transitions(ros) -> None:
    node = ros.node(autostart=False)
    client = ros.side("lifecycle", 20.0)
    seen = ros.result(client, timeout=60)
    _, node_err = ros.stop(node)
    assert "steps" in seen, f"{seen}; node log:\n{node_err}"
    steps = {s["step"]: s for s in seen["steps"]}
    assert [s["success"] for s in seen["steps"]] == [True] * 4, f"{seen}\n{node_err}"
    assert [s["state"] for s in seen["steps"]] == ["inactive", "active", "inactive",
                                                   "unconfigured"]
    assert steps["configure"]["scan_subscribers"] == 0
    assert steps["configure"]["tracks_publishers"] == 0
    active = steps["activate"]
    assert (active["scan_subscribers"], active["odom_subscribers"],
            active["tracks_publishers"], active["diagnostics_publishers"]) == (1, 1, 1, 1)
    for name in ("deactivate", "cleanup"):
        s = steps[name]
        assert (s["scan_subscribers"], s["odom_subscribers"], s["tracks_publishers"],
                s["diagnostics_publishers"]) == (0, 0, 0, 0), f"{name}: {s}"

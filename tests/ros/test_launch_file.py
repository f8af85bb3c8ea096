"""launch/drow.launch.py needs a full ROS 2 install (launch, launch_ros) that the pip wheels do
not bring; checked here for what it starts: the installed drow-node executable, the shipped
parameters file, the node name the lifecycle commands use, and transitions configure -> activate."""

from __future__ import annotations

import ast
import shutil

from fusion.ros_node import NODE_NAME
from tests.conftest import REPO

LAUNCH = REPO / "launch" / "drow.launch.py"


def _calls(tree: ast.AST) -> dict[str, list[ast.Call]]:
    out: dict[str, list[ast.Call]] = {}
    for n in ast.walk(tree):
        if isinstance(n, ast.Call):
            name = n.func.id if isinstance(n.func, ast.Name) else getattr(n.func, "attr", "")
            out.setdefault(name, []).append(n)
    return out


def test_launch_file_starts_the_installed_node_with_the_shipped_parameters():
    tree = ast.parse(LAUNCH.read_text())
    calls = _calls(tree)
    (node,) = calls["LifecycleNode"]
    kw = {k.arg: k.value for k in node.keywords}
    assert ast.literal_eval(kw["executable"]) == "drow-node" and shutil.which("drow-node")
    assert ast.literal_eval(kw["name"]) == NODE_NAME
    defaults = [c for c in calls["DeclareLaunchArgument"]
                if ast.literal_eval(c.args[0]) == "params_file"]
    assert defaults and (REPO / "config" / "ros2.yaml").is_file()
    assert '"config" / "ros2.yaml"' in LAUNCH.read_text()
    transitions = [a.attr for a in ast.walk(tree) if isinstance(a, ast.Attribute)
                   and a.attr.startswith("TRANSITION_")]
    assert transitions == ["TRANSITION_CONFIGURE", "TRANSITION_ACTIVATE"]
    handler = calls["OnStateTransition"][0]
    states = {k.arg: ast.literal_eval(k.value) for k in handler.keywords
              if k.arg in ("start_state", "goal_state")}
    assert states == {"start_state": "configuring", "goal_state": "inactive"}

"""Command-line mistakes in drow-node and benchmarks/node.py are clear errors."""

import subprocess
import sys

import pytest

from tests.conftest import REPO


def test_a_node_param_without_assignment_is_refused():
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "node.py"), "--node-param",
                          "heap_trim_period_s=0.0"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "--node-param 'heap_trim_period_s=0.0': expected NAME:=VALUE" in out.stderr


@pytest.mark.parametrize("param, says", [
    ("heap_trim_period_s:=0", ["heap_trim_period_s", "write 1.0, not 1"]),  # INTEGER for DOUBLE
    ("heap_trim_period_s:=-1.0", ["heap_trim_period_s", "-1.0"]),            # out of its range
    ("model:=5", ["model", "INTEGER"])])                                     # not a string
def test_a_bad_parameter_value_is_a_clear_error(ros, param, says):
    """A value ROS refuses at declaration ends the node with a one-line error naming the
    parameter (the decimal-point hint only where an integer met a floating-point parameter)."""
    node = ros.node(param)
    _, err = node.communicate(timeout=60)
    assert node.returncode == 2, err[-2000:]
    assert "Traceback" not in err and all(s in err for s in says), err[-2000:]
    assert ("decimal point" in err) == param.endswith(":=0")

"""ROS 2 test fixtures: each side in its own process, Fast DDS on this machine only
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and a random ROS_DOMAIN_ID per test, so parallel runs
never meet. Skipped with the reason where rclpy cannot be imported."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import REPO

try:
    import rclpy  # noqa: F401
except ImportError as exc:  # the ros-jazzy-rclpy wheels are not installed
    pytest.skip(f"rclpy cannot be imported ({exc}); pip install -e . installs it",
                allow_module_level=True)

BIN = Path(sys.executable).parent


class RosProcesses:
    """Start processes on one private ROS domain; all are stopped (SIGINT, then kill) at the end."""

    def __init__(self, domain: int) -> None:
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "PYTHONUNBUFFERED": "1"}
        self.procs: list[subprocess.Popen] = []

    def start(self, *cmd: str) -> subprocess.Popen:
        p = subprocess.Popen(list(cmd), cwd=REPO, env=self.env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        return p

    def node(self, *params: str, autostart: bool = True) -> subprocess.Popen:
        """drow-node with config/ros2.yaml and `-p name:=value` overrides."""
        cmd = [str(BIN / "drow-node"), *(["--autostart"] if autostart else []), "--ros-args",
               "--params-file", str(REPO / "config" / "ros2.yaml")]
        for p in params:
            cmd += ["-p", p]
        return self.start(*cmd)

    def side(self, mode: str, seconds: float) -> subprocess.Popen:
        return self.start(sys.executable, "-m", "tests.ros.ros_side", mode, str(seconds))

    @staticmethod
    def result(p: subprocess.Popen, timeout: float) -> dict:
        out, err = p.communicate(timeout=timeout)
        assert p.returncode == 0, f"{p.args} failed ({p.returncode}):\n{err[-3000:]}"
        return json.loads(out.strip().splitlines()[-1])

    def stop(self, p: subprocess.Popen) -> tuple[str, str]:
        """SIGINT (a clean shutdown), then kill; returns (stdout, stderr)."""
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            return p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            return p.communicate()

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                self.stop(p)


@pytest.fixture
def ros() -> Iterator[RosProcesses]:
    procs = RosProcesses(random.SystemRandom().randint(1, 200))
    try:
        yield procs
    finally:
        procs.close()


@pytest.fixture(scope="session")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated log (120 scans, odometry, /tf_static) as drow-sim writes it."""
    out = tmp_path_factory.mktemp("sim")
    subprocess.run([str(BIN / "drow-sim"), "--out", str(out), "--split", "test", "--scans",
                    "120", "--seed", "3", "--format", "mcap"], check=True, capture_output=True,
                   cwd=REPO)
    (log,) = sorted(out.rglob("*.mcap"))
    return log


@pytest.fixture(scope="module")
def context():
    """An rclpy context of its own, on a random private domain, for in-process node tests
    (no DDS traffic is expected; the domain keeps stray discovery apart)."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.SystemRandom().randint(101, 230))
    yield ctx
    rclpy.shutdown(context=ctx)

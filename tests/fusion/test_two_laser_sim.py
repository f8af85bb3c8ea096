"""The pipeline on a simulated two-laser log: detector output through the tracker, end to end.

`drow-sim` writes a short log of the MiR-like two-laser robot (`config/sim_two_lasers.yaml`) with
noise-free odometry (odom == the world up to a fixed transform), `fusion.Pipeline` replays it as
`drow-run` does (mounts from the log's /tf_static) with the shipped default detector, and the
confirmed tracks are compared, in odom, with where the simulated agents really were. A second
replay with the two lasers' mounts swapped in the fusion config must do clearly worse: the
first check would fail if the simulator wrote a laser's scans in the other laser's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

from drow_detect.data.mcap_io import McapLog, McapLogWriter
from drow_detect.detector import Detection as LaserDetection
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from drow_track.io_jsonl import read_tracks
from evaluation.sim.cli import main as drow_sim
from evaluation.sim.config import SensorConfig, load_sim_config
from evaluation.sim.lasers import mounted
from evaluation.sim.simulator import Recording
from fusion.config import FusionConfig, LaserConfig
from fusion.pipeline import Pipeline
from fusion.replay import Replay, plan_log

REPO = Path(__file__).resolve().parents[2]
SPLIT, SEED, SCANS = "val", 3, 80  # 80 front + 79 back scans: 6.3 s at 12.7 Hz
RADIUS = 0.5  # a confirmed track within this of an agent is on it (the evaluation's headline R)


class CachedDetector:
    """The shipped detector, run once per scan (in batches) for both replays: swapping the
    mounts changes where detections go, not what the detector sees in the laser frame."""

    def __init__(self, detector: Detector, log: Path) -> None:
        self.detector, self.temporal, self.config = detector, detector.temporal, detector.config
        mcap = McapLog(log)
        scans = [s for t in mcap.scan_topics() for s in mcap.scans(t)]
        dets = [d for k in range(0, len(scans), 64) for d in detector.detect_batch(scans[k:k + 64])]
        self.cache = {(s.frame_id, s.stamp): d for s, d in zip(scans, dets)}

    def detect(self, scan: Scan) -> list[LaserDetection]:
        return self.cache[(scan.frame_id, scan.stamp)]

    def warm_up(self, n_windows: int) -> int:
        return 0  # nothing runs the network here


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory) -> tuple[Path, Recording]:
    """A two-laser log with noise-free odometry, and the recording (re-simulated) behind it."""
    root = tmp_path_factory.mktemp("two_laser_sim")
    data = yaml.safe_load((REPO / "config" / "sim_two_lasers.yaml").read_text())
    data["robot"]["odometry"] = {k: 0.0 for k in data["robot"]["odometry"]}
    path = root / "sim.yaml"
    path.write_text(yaml.safe_dump(data))
    assert drow_sim(["--out", str(root), "--split", SPLIT, "--scans", str(SCANS), "--seed",
                     str(SEED), "--format", "mcap", "--config", str(path), "--quiet"]) == 0
    return root / SPLIT / f"sim-{SPLIT}-{SEED}-0.mcap", Recording(load_sim_config(path), SPLIT, SEED)


def _truth(rec: Recording) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """Per front-laser scan stamp: every agent's position in odom (from the noise-free odometry
    and the front laser's mount, as the pipeline moves detections), and whether it is outside
    the front laser's 270 deg field of view (only the back laser can see it)."""
    out = {}
    for f in rec.frames(SCANS):
        lx, ly, lyaw = mounted(f.odom, rec.sensor)
        c, s = math.cos(lyaw), math.sin(lyaw)
        xy = np.array([[o.x, o.y] for o in f.truth.objects]).reshape(-1, 2)
        odom = np.stack([lx + c * xy[:, 0] - s * xy[:, 1], ly + s * xy[:, 0] + c * xy[:, 1]], 1)
        out[f.scan.stamp] = odom, np.abs(np.arctan2(xy[:, 1], xy[:, 0])) > math.radians(135.0)
    return out


def _replay(log: Path, config: FusionConfig, detector: CachedDetector, out: Path) -> list[dict]:
    """`drow-run LOG --out OUT.mcap --jsonl OUT.jsonl` with `detector`: the tracks lines."""
    mcap = McapLog(log)
    plan = plan_log(mcap, config)
    assert plan.odometry == "odometry" and not plan.notes
    pipe = Pipeline(config, detector=detector, mounts=plan.mounts)
    with McapLogWriter(out.with_suffix(".mcap")) as w, out.with_suffix(".jsonl").open("w") as j:
        Replay(mcap, config, pipe, plan).run(w, j)
    assert pipe.counters["tracked"] == pipe.counters["scans"] == 2 * SCANS - 1
    return read_tracks(out.with_suffix(".jsonl"))


@dataclass
class Score:
    """How the confirmed tracks after each front scan match the agents."""

    on_agent: int = 0  # confirmed tracks within RADIUS of an agent
    off_agent: int = 0  # confirmed tracks farther than that from every agent
    behind: int = 0  # of the first, on an agent outside the front laser's view (back laser only)
    agents: set[int] = field(default_factory=set)  # agents with such a track at some scan

    @property
    def share(self) -> float:
        return self.on_agent / max(self.on_agent + self.off_agent, 1)

    def __str__(self) -> str:
        return (f"{self.share:.3f} of {self.on_agent + self.off_agent} confirmed tracks on an "
                f"agent ({self.behind} behind), {len(self.agents)} agents")


def _score(lines: list[dict], truth: dict[float, tuple[np.ndarray, np.ndarray]]) -> Score:
    stamps = np.array(sorted(truth))
    score = Score()
    for line in lines:
        if line["laser"] != "/scan":
            continue
        k = int(np.argmin(np.abs(stamps - line["stamp"])))
        assert abs(stamps[k] - line["stamp"]) < 1e-6  # the tracks after this very scan
        agents, unseen_by_front = truth[stamps[k]]
        for t in line["tracks"]:
            if t["status"] != "confirmed":
                continue
            d = np.hypot(agents[:, 0] - t["x"], agents[:, 1] - t["y"])
            if d.size and d.min() <= RADIUS:
                score.on_agent += 1
                score.behind += int(unseen_by_front[int(d.argmin())])
                score.agents.add(int(d.argmin()))
            else:
                score.off_agent += 1
    return score


def _mount(s: SensorConfig) -> tuple[float, float, float]:
    return s.mount_x, s.mount_y, math.radians(s.mount_yaw_deg)


def test_tracks_of_both_lasers_land_on_the_agents_and_swapped_mounts_do_not(sim_log, tmp_path):
    log, rec = sim_log
    truth = _truth(rec)
    detector = CachedDetector(Detector.load(None), log)
    lines = _replay(log, FusionConfig(), detector, tmp_path / "right")
    assert {line["laser"] for line in lines} == {"/scan", "/scan_back"}
    right = _score(lines, truth)
    print(f"mounts from /tf_static: {right}")
    front, back = _mount(rec.sensor), _mount(rec.lasers[0].sensor)
    mounts = plan_log(McapLog(log), FusionConfig()).mounts  # what the first replay used
    assert mounts["/scan"] == pytest.approx(front) and mounts["/scan_back"] == pytest.approx(back)
    swapped = FusionConfig(lasers=(LaserConfig(topic="/scan", mount=back),
                                   LaserConfig(topic="/scan_back", mount=front)))
    wrong = _score(_replay(log, swapped, detector, tmp_path / "swapped"), truth)
    print(f"mounts swapped: {wrong}")
    # measured (val 3, 80 front scans, shipped default model): 0.800 of 469 confirmed tracks on an
    # agent, 116 of them on agents only the back laser sees, 10 agents; swapped: 0.000 of 467, 0
    # agents. With only the back laser's mount wrong: 0.806 of 273 but 2 behind; with the front
    # laser alone: 0.760 of 325, 9 behind (tracks coasting out of its view): `behind` is what
    # says the back laser's frame is right. (Seeds test 1, train 2, val 5, 100 scans: right
    # 0.58-0.81 on an agent, swapped 0.00-0.06.)
    assert right.share > 0.6 and len(right.agents) >= 6 and right.behind >= 40, str(right)
    assert wrong.share < 0.25 and wrong.on_agent < right.on_agent / 4, str(wrong)

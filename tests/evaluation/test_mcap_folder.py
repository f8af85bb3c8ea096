"""`drow-eval --data FOLDER` of MCAP logs (as `drow-sim --format mcap` writes them): the logs'
frames pooled into one evaluation, each log scored as on its own."""

from __future__ import annotations

import json
from pathlib import Path

from evaluation.cli import main
from evaluation.sim.cli import main as sim_main

SIM_ONLY = Path(__file__).resolve().parents[2] / "drow_detect" / "weights" / "sim_only.pt"


def test_folder_of_logs_pools_the_logs(tmp_path):
    cfg = tmp_path / "short.yaml"
    cfg.write_text("recording:\n  scans_per_recording: 60\n")
    assert sim_main(["--out", str(tmp_path / "s"), "--split", "test", "--scans", "120", "--seed", "3",
                     "--format", "mcap", "--annotate-all", "--config", str(cfg), "--quiet"]) == 0
    folder = tmp_path / "s" / "test"
    logs = sorted(folder.glob("*.mcap"))
    assert len(logs) == 2
    each = []
    for i, log in enumerate(logs):
        assert main(["--data", str(log), "--model", str(SIM_ONLY), "--out", str(tmp_path / f"e{i}"),
                     "--no-plots", "-q"]) == 0
        each.append(json.loads((tmp_path / f"e{i}" / "metrics.json").read_text()))
    assert main(["--data", str(folder), "--model", str(SIM_ONLY), "--out", str(tmp_path / "all"),
                 "--no-plots", "-q"]) == 0
    pooled = json.loads((tmp_path / "all" / "metrics.json").read_text())
    assert pooled["n_frames"] == sum(m["n_frames"] for m in each) == 120
    for c in ("agnostic", "wheelchair", "walker", "person"):
        for key in ("n_gt", "n_det"):
            assert pooled["radius_0.5"][c][key] == sum(m["radius_0.5"][c][key] for m in each)
    # detection files are joined to one log at a time
    assert main(["--data", str(folder), "--detections", str(tmp_path / "none.jsonl"),
                 "--out", str(tmp_path / "x"), "-q"]) == 2

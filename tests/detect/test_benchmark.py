import json

import pytest
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "detector.py"


@pytest.mark.parametrize("scans,extra", [(1, []), (5, ["--per-class-offsets"]),
                                         (1, ["--beams", "768"])])
def test_benchmark_json_keys(scans, extra):
    out = subprocess.run([sys.executable, str(BENCH), "--json", "--repeats", "3",
                          "--scans", str(scans), *extra],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    res = json.loads(out)
    for key in ("cutout_ms", "network_ms", "voting_ms", "total_ms", "baseline_ms"):
        assert res[key] > 0, key
    assert res["beams"] == (768 if "--beams" in extra else 450)
    assert res["votes"] > 0 and res["detections"] > 0
    assert res["scans"] == scans
    assert res["offsets"] == ("per_class" if "--per-class-offsets" in extra else "shared")


def test_benchmark_times_a_call_after_idling():
    out = subprocess.run([sys.executable, str(BENCH), "--json", "--repeats", "3", "--idle-ms", "5"],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    res = json.loads(out)
    assert res["idle_ms"] == 5 and res["after_idle_ms"] > 0 and res["same_spot_ms"] > 0
    bad = subprocess.run([sys.executable, str(BENCH), "--idle-ms", "-1"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--idle-ms must be >= 0" in bad.stderr


def test_training_benchmark_runs_both_variants():
    bench = BENCH.parent / "training.py"
    out = subprocess.run([sys.executable, str(bench), "--json", "--repeats", "2", "--batch", "64",
                          "--threads", "1"], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    res = json.loads(out)
    assert res["fast_dropout_s"] > 0 and res["nn_dropout_s"] > 0 and res["threads"] == 1
    assert res["ratio"] == res["nn_dropout_s"] / res["fast_dropout_s"]


def test_training_benchmark_baseline_really_uses_nn_dropout():
    import importlib.util

    import torch

    spec = importlib.util.spec_from_file_location("training_bench", BENCH.parent / "training.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from drow_detect.network import DrowNet, FastDropout

    net = mod.with_nn_dropout(DrowNet(3))
    kinds = [type(m) for m in net.modules()]
    assert kinds.count(torch.nn.Dropout) == 5 and FastDropout not in kinds


def test_operating_point_benchmark_of_a_model_against_itself(tmp_path):
    """A model against itself: its own curve passes through its operating point, so the best
    baseline recall at that precision is at least the model's recall (difference <= 0)."""
    from evaluation.sim.cli import main as sim_main

    assert sim_main(["--out", str(tmp_path / "s"), "--split", "val", "--scans", "120", "--seed", "6",
                     "--annotate-all", "--quiet"]) == 0
    default = BENCH.parents[1] / "drow_detect" / "weights" / "default.pt"
    out = subprocess.run([sys.executable, str(BENCH.parent / "operating_point.py"), "--json",
                          "--model", str(default), "--baseline", str(default),
                          "--data", str(tmp_path / "s" / "val")],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    rows = json.loads(out)
    assert {r["class"] for r in rows} == {"wheelchair", "walker", "person"}
    assert all(r["difference"] <= 1e-12 and r["threshold"] > 0 for r in rows)
    assert any(r["recall"] > 0.3 for r in rows)


def test_checkpoint_benchmark_times_each_model_per_round(tmp_path):
    """benchmarks/checkpoints.py: the shipped single-scan models, two rounds each; a temporal
    checkpoint is refused with a message (it needs a history)."""
    weights = BENCH.parents[1] / "drow_detect" / "weights"
    bench = BENCH.parent / "checkpoints.py"
    models = [str(weights / "default.pt"), str(weights / "sim_only.pt")]
    out = subprocess.run([sys.executable, str(bench), "--json", "--rounds", "2", "--repeats", "3",
                          "--model", *models], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    res = json.loads(out)
    assert list(res["models"]) == models
    for m in res["models"].values():
        assert len(m["round_medians_ms"]) == 2 and m["median_ms"] > 0
        assert m["detections"] > 0
    assert res["models"][models[0]]["offsets"] == "per_class"
    assert res["models"][models[1]]["offsets"] == "shared"
    bad = subprocess.run([sys.executable, str(bench), "--model", str(weights / "temporal.pt")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "need a history" in bad.stderr

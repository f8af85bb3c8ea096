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

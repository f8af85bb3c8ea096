import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "detector.py"


def test_benchmark_json_keys():
    out = subprocess.run([sys.executable, str(BENCH), "--json", "--repeats", "3"],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    res = json.loads(out)
    for key in ("cutout_ms", "network_ms", "voting_ms", "total_ms", "baseline_ms"):
        assert res[key] > 0, key
    assert res["beams"] == 450 and res["votes"] > 0 and res["detections"] > 0

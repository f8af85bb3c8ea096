"""`evaluation.real_stats` (drow-eval realstats): statistics of real vs simulated scans."""

import json
import math
from pathlib import Path

import numpy as np

from drow_detect.scan import Scan
from evaluation.real_stats import edge_stats, main, no_return_codes, segment

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "realdata" / "labelled" / "mir_legs_front.mcap"


def _scan(r, rmin=0.05, rmax=29.0):
    r = np.asarray(r, float)
    return Scan(r, -0.5 * (len(r) - 1) * math.radians(0.5), math.radians(0.5), rmin, rmax)


def test_segment_edges_and_codes():
    r = [2.0] * 5 + [5.0] * 5 + [0.0, np.nan, np.inf, 30.0, 0.01]
    s = _scan(r)
    assert [len(c) for c in segment(s, 0.13)] == [5, 5]
    assert edge_stats(s) == (1, 0)
    mixed = _scan([2.0] * 5 + [3.5] + [5.0] * 5)
    assert edge_stats(mixed) == (1, 1)
    assert no_return_codes(s) == {"nan": 1, "inf": 1, "zero": 1, "above_max": 1, "below_min": 1}


def test_realstats_command(tmp_path):
    from evaluation.sim.cli import main as sim_main

    assert sim_main(["--out", str(tmp_path / "sim"), "--split", "val", "--scans", "20", "--seed", "1",
                     "--format", "mcap", "--quiet"]) == 0
    real = [str(REAL)] if REAL.is_file() else []
    assert main(["--real", *real, "--sim", f"s={tmp_path / 'sim' / 'val'}", "--out", str(tmp_path / "o"),
                 "--max-scans", "10"] if real else
                ["--sim", f"s={tmp_path / 'sim' / 'val'}", "--out", str(tmp_path / "o"), "--max-scans", "10"]) == 0
    stats = json.loads((tmp_path / "o" / "realstats.json").read_text())
    assert stats["s"]["kind"] == "sim" and stats["s"]["scans"] == 10
    assert abs(sum(stats["s"]["clusters"]["hist_share"]) - 1.0) < 1e-9
    assert stats["s"]["no_return"]["codes_share"]["inf"] == 1.0
    if real:
        mir = stats["mir_legs_front"]
        assert mir["lasers"] == [{"n_beams": 541, "increment_deg": -0.5, "range_max": 29.0}]
        assert mir["returns"]["person"]["objects"] > 0
    assert (tmp_path / "o" / "realstats.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["--out", str(tmp_path / "o")]) == 2

"""The shipped models (single-scan and temporal) find simulated wheelchairs, walkers and persons."""

import numpy as np
import pytest
import torch

from drow_detect.detector import DEFAULT_WEIGHTS, TEMPORAL_WEIGHTS, Detector
from evaluation.sim.config import SimConfig
from evaluation.sim.simulator import Recording


def test_default_model_ships_inside_the_package_and_loads_on_cpu():
    assert DEFAULT_WEIGHTS.is_file(), f"no shipped model at {DEFAULT_WEIGHTS}"
    assert DEFAULT_WEIGHTS.stat().st_size < 2_000_000
    det = Detector.load()
    assert det.classes == ("wheelchair", "walker", "person")
    assert next(det.model.parameters()).device.type == "cpu"


FLOOR = {"wheelchair": 0.8, "walker": 0.5, "person": 0.5}


def found_rates(det: Detector) -> dict[str, tuple[int, int]]:
    """Per class (found with the right class within 0.5 m, present) over clearly visible (>= 8
    returns), close (<= 6 m) objects on every 10th scan of four simulated test scenes. A
    temporal model sees every scan of the scenes through its history (odometry poses)."""
    found = {c: [0, 0] for c in det.classes}
    frames, inputs = [], []
    for seed in (11, 12, 13, 14):
        history = det.history()
        for f in Recording(SimConfig(), "test", seed=seed).frames(400):
            keep = f.index % 10 == 0
            if det.temporal:
                ch = history.step(f.scan, f.odom, det.config.cutout.padding_depth,
                                  inputs=keep, base=True)
            if keep:
                frames.append(f)
                if det.temporal:
                    inputs.append(ch)
    dets_all = det.detect_batch([f.scan for f in frames], inputs if det.temporal else None)
    for frame, dets in zip(frames, dets_all):
        for obj in frame.gt.objects:
            if frame.returns.get(obj.id, 0) < 8 or np.hypot(obj.x, obj.y) > 6.0:
                continue
            found[obj.cls][1] += 1
            hit = [d for d in dets if d.score > 0.3 and np.hypot(d.x - obj.x, d.y - obj.y) < 0.5]
            if hit and max(hit, key=lambda d: d.score).cls == obj.cls:
                found[obj.cls][0] += 1
    return {c: (ok, n) for c, (ok, n) in found.items()}


def test_default_model_finds_each_class_where_it_is():
    """The shipped model (simulator and real data) finds wheelchair 0.91, walker 0.61 of only 38,
    person 0.61 here (the simulator-only model: 0.90, 0.55, 0.73). The floors sit about 0.1 below,
    so a retrained model must be about as good, and an untrained or broken one (about 0) fails.
    """
    for cls, (ok, n) in found_rates(Detector.load()).items():
        assert n >= 30, f"scenario has too few visible {cls}s ({n})"
        assert ok / n >= FLOOR[cls], f"{cls}: found {ok} of {n} with the right class within 0.5 m"


@pytest.mark.skipif(not torch.ops.mkldnn._is_mkldnn_bf16_supported(),
                    reason="this CPU/torch build has no bfloat16 oneDNN kernels")
def test_default_model_in_bfloat16_finds_what_float32_finds():
    """bfloat16 inference (`inference.precision`, drow-run's default on AMX CPUs) moves scores
    by ~1e-3: on these scenes the found counts differ by at most one object per class
    (measured: identical), and the precision really is bfloat16."""
    det = Detector.load(precision="bfloat16")
    assert det.precision == "bfloat16" and Detector.load().precision == "float32"
    ref, got = found_rates(Detector.load()), found_rates(det)
    for cls in ref:
        assert got[cls][1] == ref[cls][1]
        assert abs(got[cls][0] - ref[cls][0]) <= 1, f"{cls}: {got[cls]} against {ref[cls]}"


TEMPORAL_FLOOR = {"wheelchair": 0.85, "walker": 0.65, "person": 0.55}


def test_shipped_temporal_model_finds_each_class_where_it_is():
    """The shipped temporal model on the same scenes, each scan with its past (odometry): the
    model card reports wheelchair 0.94, walker 0.82 (38 objects), person 0.71; the floors sit
    about 0.1 to 0.15 below."""
    assert TEMPORAL_WEIGHTS.is_file() and TEMPORAL_WEIGHTS.stat().st_size < 2_000_000
    det = Detector.load(TEMPORAL_WEIGHTS)
    assert det.temporal and det.config.temporal.scans == 5
    assert det.config.temporal.laser_mount == (0.25, 0.0, 0.0)  # the simulated robot's
    assert det.config.network.offsets == "per_class" and det.model.offset_sets == 3
    for cls, (ok, n) in found_rates(det).items():
        assert n >= 30, f"scenario has too few visible {cls}s ({n})"
        assert ok / n >= TEMPORAL_FLOOR[cls], f"{cls}: found {ok} of {n} with the right class"


def test_default_model_on_real_scans(realdata, tmp_path):
    """Guards of the model card's real numbers: person AP inside the region of a validation file
    (0.981 shipped; the simulator-only model 0.966), and false detections per scan in the first
    150 scans of the real empty room's left laser (shipped about 1.2 person and 0.3
    wheelchair/walker at score >= 0.5 over the whole file; the simulator-only model 3.0 and 1.3)."""
    import json

    from drow_detect.data.mcap_io import McapLog
    from evaluation.cli import main as eval_main

    out = tmp_path / "ev"
    assert eval_main(["--data", str(realdata / "labelled" / "leigh_walking_person_7.mcap"),
                      "--out", str(out), "--no-plots", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["region"]["applied"] and m["radius_0.5"]["person"]["ap"] >= 0.95
    det = Detector.load()
    scans = list(McapLog(realdata / "leigh_empty_room.mcap").scans("/left_scan"))[:150]
    dets = [d for ds in det.detect_batch(scans) for d in ds if d.score >= 0.5]
    person = sum(d.cls == "person" for d in dets) / len(scans)
    aids = sum(d.cls != "person" for d in dets) / len(scans)
    assert person <= 2.0 and aids <= 0.6, (person, aids)

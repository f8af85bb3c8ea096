import json
import math

import numpy as np
import pytest
import torch

from drow_detect.config import DetectorConfig
from drow_detect.detections_io import ScanDetections, dumps_line, read_jsonl, write_jsonl
from drow_detect.detection import Detection
from drow_detect.detector import Detector
from drow_detect.network import DrowNet
from drow_detect.scan import Scan


def constant_net(logits, offsets=(0.0, 0.0)) -> DrowNet:
    """A net that ignores its input: class logits and offsets from the head's bias."""
    net = DrowNet(len(logits) - 1).eval()
    with torch.no_grad():
        net.head.bias.copy_(torch.tensor([*logits, *offsets], dtype=torch.float32))
    return net


def blob_scan(x=3.0, y=0.5, radius=0.15, inc=math.radians(0.5)) -> Scan:
    """Only a leg-sized disc returns; every other beam is a no-return."""
    n = 450
    start = -math.radians(112.25) if inc > 0 else math.radians(112.25)
    ang = start + np.arange(n) * inc
    d = math.hypot(x, y)
    off = ang - math.atan2(y, x)
    across = d * np.sin(off)
    r = np.where((np.abs(across) < radius) & (np.cos(off) > 0),
                 d * np.cos(off) - np.sqrt(np.maximum(radius ** 2 - across ** 2, 0)), np.nan)
    return Scan(r, start, inc, 0.01, 29.95)


def test_end_to_end_one_object():
    # walker logit highest, offsets push the vote 0.15 m further along the ray (to the centre)
    det = Detector(constant_net([-2.0, 0.0, 2.0, -1.0], (0.0, 0.15)), DetectorConfig())
    out = det.detect(blob_scan())
    assert len(out) == 1
    d = out[0]
    assert isinstance(d, Detection) and d.cls == "walker"
    assert math.hypot(d.x - 3.0, d.y - 0.5) < 0.15
    assert set(d.probs) == {"wheelchair", "walker", "person"}
    assert abs(sum(d.probs.values()) - 1) < 1e-9 and max(d.probs, key=d.probs.get) == "walker"
    assert 0 < d.score < 1


def test_background_net_detects_nothing():
    det = Detector(constant_net([3.0, 0.0, 0.0, 0.0]), DetectorConfig())
    assert det.detect(blob_scan()) == []
    # the untrained (zero-output) net: p(object) = 3/4 > T, so it does vote; no crash on
    # a scan with only no-returns
    zero = Detector(DrowNet(3), DetectorConfig())
    assert zero.detect(Scan.drow(np.full(450, np.nan))) == []


def test_batch_equals_single_and_negative_increment():
    det = Detector(constant_net([-1.0, 1.0, 0.0, 0.0], (0.05, 0.1)), DetectorConfig())
    scans = [blob_scan(), blob_scan(2.0, -1.0), blob_scan(inc=-math.radians(0.5)),
             blob_scan(4.0, 1.0, inc=math.radians(0.33))]
    batch = det.detect_batch(scans)
    assert batch == [det.detect(s) for s in scans]
    assert batch[0] == batch[2]          # same scene, mirrored beam order
    assert det.detect_batch([]) == []


def test_model_and_config_must_agree():
    with pytest.raises(ValueError, match="classes"):
        Detector(DrowNet(2), DetectorConfig())


def test_detections_jsonl_round_trip(tmp_path):
    d = Detection(2.1, -0.4, 0.93, "walker", {"wheelchair": 0.02, "walker": 0.88, "person": 0.1})
    item = ScanDetections(17, 1.31, "laser", (d,))
    line = json.loads(dumps_line(item))
    assert line == {"seq": 17, "stamp": 1.31, "frame_id": "laser", "detections": [
        {"x": 2.1, "y": -0.4, "score": 0.93, "class": "walker",
         "probs": {"wheelchair": 0.02, "walker": 0.88, "person": 0.1}}]}
    p = tmp_path / "d.jsonl"
    with p.open("w") as fp:
        assert write_jsonl(fp, [item, ScanDetections(None, 2.0, "laser", ())]) == 2
    back = list(read_jsonl(p))
    assert back == [item, ScanDetections(None, 2.0, "laser", ())]
    p.write_text('{"seq": 1}\n')
    with pytest.raises(ValueError, match="d.jsonl:1"):
        list(read_jsonl(p))


@pytest.mark.parametrize("scans", [1, 3])
def test_warm_up_runs_each_padded_batch_shape_once_and_changes_no_result(scans):
    """warm_up(n) runs the network on every multiple of WINDOW_BUCKET up to n rounded up, once
    per detector (single-scan and temporal inputs); detections are the same before and after."""
    from drow_detect.config import TemporalConfig
    from drow_detect.detector import WINDOW_BUCKET
    from tests.detect.helpers import random_net

    cfg = DetectorConfig(temporal=TemporalConfig(scans=scans))
    det = Detector(random_net(3, in_channels=scans), cfg)
    calls = []
    real = det.run_network
    det.run_network = lambda w: (calls.append(w.shape), real(w))[1]
    assert det.warm_up(100) == 4  # 128, 96, 64, 32 windows: the commonest (largest) first
    tail = (cfg.cutout.n_samples,) if scans == 1 else (scans, cfg.cutout.n_samples)
    assert calls == [(m * WINDOW_BUCKET, *tail) for m in (4, 3, 2, 1)]
    assert det.warm_up(100) == 0 and det.warm_up(128) == 0
    assert det.warm_up(129) == 1 and calls[-1][0] == 160
    assert det.warm_up(0) == 0
    if scans == 1:
        scan = blob_scan()
        fresh = Detector(random_net(3), DetectorConfig())
        before = [(d.x, d.y, d.score) for d in fresh.detect(scan)]
        fresh.warm_up(scan.n_beams)
        assert [(d.x, d.y, d.score) for d in fresh.detect(scan)] == before


def test_warm_up_keeps_to_its_time_budget_and_to_one_shape_without_skipping():
    from drow_detect.config import VotingConfig
    from drow_detect.detector import WINDOW_BUCKET
    from tests.detect.helpers import random_net

    det = Detector(random_net(3), DetectorConfig())
    assert det.warm_up(450, budget_s=0.0) == 1 and det._warm == {15 * WINDOW_BUCKET}
    every = Detector(random_net(3), DetectorConfig(voting=VotingConfig(skip_no_return=False)))
    assert every.warm_up(450) == 1 and every._warm == {15 * WINDOW_BUCKET}

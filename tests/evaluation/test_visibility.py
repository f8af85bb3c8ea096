"""`drow-eval visibility`: recall by returns, hand-counted frames and the command end to end."""

import json

import numpy as np
import pytest

from drow_detect.data.ground_truth import GtObject
from drow_detect.detection import Detection
from evaluation.cli import main as eval_main
from evaluation.visibility import VisibilityCounts

CLASSES = ("wheelchair", "walker", "person")
OBJECTS = (GtObject(1, "wheelchair", 2.0, 0.0), GtObject(2, "walker", 4.0, 0.0),
           GtObject(3, "person", 6.0, 1.0), GtObject(4, "person", 8.0, 0.0))
RETURNS = {1: 10, 2: 3, 3: 6}  # object 4 has no return: not counted
DETS = (Detection(2.1, 0.0, 0.9, "walker"),  # on the wheelchair, wrong class
        Detection(4.2, 0.0, 0.2, "walker"),  # on the walker, low score
        Detection(6.0, 1.3, 0.8, "person"),  # on the person
        Detection(8.0, 0.0, 0.7, "person"))  # on the person without returns: ignored


def test_bins_and_hand_counted_frames():
    c = VisibilityCounts(CLASSES, (1, 5, 8))
    assert c.labels() == ["1-4", "5-7", ">=8"]
    assert [c.bin_of(k) for k in (1, 4, 5, 7, 8, 100)] == [0, 0, 1, 1, 2, 2]
    c.add_frame(OBJECTS, RETURNS, DETS, radius=0.5, threshold=0.3)
    assert c.n.tolist() == [[0, 0, 1], [1, 0, 0], [0, 1, 0]]
    assert c.found_any.tolist() == [[0, 0, 1], [0, 0, 0], [0, 1, 0]]
    assert c.found_class.tolist() == [[0, 0, 0], [0, 0, 0], [0, 1, 0]]
    c.add_frame(OBJECTS, RETURNS, DETS, radius=0.5, threshold=0.0)  # the walker's detection counts
    assert c.found_class[1, 0] == 1 and c.found_any[1, 0] == 1 and c.frames == 2
    rows = c.to_json()["classes"]["walker"]
    assert rows[0] == {"bin": "1-4", "objects": 2, "recall_class": 0.5, "recall_any_class": 0.5}
    assert rows[1]["recall_class"] is None  # no walker with 5-7 returns


def test_one_detection_finds_one_object():
    c = VisibilityCounts(CLASSES, (1,))
    two = (GtObject(1, "person", 3.0, 0.0), GtObject(2, "person", 3.0, 0.4))
    c.add_frame(two, {1: 9, 2: 9}, [Detection(3.0, 0.2, 0.5, "person")], 0.5, 0.0)
    assert c.n[2, 0] == 2 and c.found_any[2, 0] == 1 and c.found_class[2, 0] == 1


def test_right_class_and_any_class_are_separate_matchings():
    """A person detection between a wheelchair and a person: the agnostic matching gives it to the
    nearer wheelchair, the person matching to the person (as drow-eval's two protocols would)."""
    c = VisibilityCounts(CLASSES, (1,))
    objs = (GtObject(1, "wheelchair", 2.0, 0.0), GtObject(2, "person", 2.4, 0.0))
    c.add_frame(objs, {1: 9, 2: 9}, [Detection(2.05, 0.0, 0.5, "person")], 0.5, 0.0)
    assert c.found_any[:, 0].tolist() == [1, 0, 0]
    assert c.found_class[:, 0].tolist() == [0, 0, 1]


def test_min_returns_is_a_bin_edge(tmp_path):
    from evaluation.visibility import main

    cfg = tmp_path / "sim.yaml"
    from drow_detect.yaml_config import repo_config_dir
    cfg.write_text((repo_config_dir() / "sim.yaml").read_text().replace("min_returns: 5 ", "min_returns: 3 "))
    assert main(["--split", "test", "--seed", "0", "--scans", "100", "--sim-config", str(cfg),
                 "--batch-every", "1", "--out", str(tmp_path / "v"), "-q"]) == 0
    data = json.loads((tmp_path / "v" / "visibility.json").read_text())
    assert data["bins"] == ["1-2", "3-4", "5-7", "8-15", "16-31", ">=32"]
    assert "labelled objects have >= 3 returns" in data["what"]


def test_bad_edges_refused():
    with pytest.raises(ValueError, match="increasing"):
        VisibilityCounts(CLASSES, (5, 1))


def test_command_on_a_short_simulated_split(tmp_path, capsys):
    out = tmp_path / "vis"
    assert eval_main(["visibility", "--split", "test", "--seed", "0", "--scans", "120",
                      "--out", str(out), "-q"]) == 0
    data = json.loads((out / "visibility.json").read_text())
    assert data["frames"] == 20  # every 5th scan of the first batch of 100
    n_objects = sum(r["objects"] for rows in data["classes"].values() for r in rows)
    assert n_objects > 0
    for rows in data["classes"].values():
        for r in rows:
            for k in ("recall_class", "recall_any_class"):
                assert r[k] is None or 0.0 <= r[k] <= 1.0
    assert (out / "visibility.png").stat().st_size > 1000
    assert "| walker |" in (out / "visibility.md").read_text()
    assert eval_main(["visibility", "--split", "test", "--seed", "0", "--scans", "0",
                      "--out", str(out), "-q"]) == 2
    assert "--scans" in capsys.readouterr().err


def test_labelled_bins_hold_exactly_the_ground_truth():
    """Objects with >= min_returns returns are counted only when the ground truth lists them."""
    from drow_detect.detector import Detector
    from evaluation.sim.config import load_sim_config
    from evaluation.sim.simulator import recordings
    from evaluation.visibility import count_split

    sim = load_sim_config()
    counts = count_split(Detector.load(), sim, "test", 0, 100, progress=False)
    n_gt = sum(len(f.gt.objects) for rec, n in recordings(sim, "test", 0, 100)
               for f in rec.frames(n) if f.annotated)
    labelled = counts.n[:, [counts.bin_of(k) for k in (5, 8, 16, 32)]].sum()
    assert labelled == n_gt > 0

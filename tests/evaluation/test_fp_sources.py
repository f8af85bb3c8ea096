"""Where scored items lie against the objects (evaluation.fp_sources), on a hand-worked scan."""

import numpy as np
import pytest

from drow_detect.data.ground_truth import GtFrame, GtObject
from drow_detect.data.region import Region
from evaluation.fp_sources import classify, report_lines, sources
from tests.evaluation.eval_builders import dets

CLASSES = ("wheelchair", "walker", "person")
# a labelled walker at (2, 0), an unlabelled (occluded) person at (5, 5)
TRUTH = GtFrame(0, 0.0, objects=(GtObject(1, "walker", 2.0, 0.0),),
                unlabelled=(GtObject(2, "person", 5.0, 5.0),))
ITEMS = dets(
    (2.3, 0.0, 0.9, "walker"),   # 0.3 m from the walker: on_object
    (2.9, 0.0, 0.8, "person"),   # 0.9 m behind it (its user's legs): near_walker
    (5.0, 5.2, 0.7, "person"),   # on the unlabelled person: on_object, not clutter
    (8.0, 0.0, 0.6, "person"),   # 6 m from the walker, 5.8 from the person: away
    (2.5, 0.0, 0.5, "walker"),   # exactly the radius, exactly the threshold: on_object
    (3.3, 0.0, 0.7, "person"),   # 1.3 m from the walker, beyond near_m 1.2: away
    (2.6, 0.0, 0.1, "walker"),   # under the threshold: not counted
)


def test_items_are_put_by_their_nearest_object():
    got = classify(ITEMS, TRUTH, 0.5, 0.5, CLASSES)
    assert got == {"on_object": 3, "near_wheelchair": 0, "near_walker": 1, "near_person": 0,
                   "near_other": 0, "away": 2}
    # a lower threshold counts the last one (0.6 m from the walker) as near it
    assert classify(ITEMS, TRUTH, 0.05, 0.5, CLASSES)["near_walker"] == 2
    # counted with a class set without walkers, what lies near the walker is near_other
    assert classify(ITEMS, TRUTH, 0.5, 0.5, ("person",))["near_other"] == 1
    # a scan with no object in view: everything is away
    assert classify(ITEMS, GtFrame(1, 0.0), 0.5, 0.5, CLASSES)["away"] == 6


def test_the_region_and_missing_truth_are_honoured():
    region = Region(np.array([[0.0, -1.0], [6.0, -1.0], [6.0, 6.0], [0.0, 6.0]]))
    inside = classify(ITEMS, TRUTH, 0.5, 0.5, CLASSES, region)
    assert inside["away"] == 1 and inside["on_object"] == 3  # (8, 0) lies outside
    s = sources([(ITEMS, TRUTH, None), (ITEMS, None, None), (ITEMS, TRUTH, region)], 0.5, 0.5,
                CLASSES)
    assert s.frames == 2 and s.counts["on_object"] == 6 and s.counts["away"] == 3
    j = s.to_json()
    assert j["per_scan"]["near_walker"] == pytest.approx(1.0) and j["threshold"] == 0.5
    assert j["radius"] == 0.5 and j["near_m"] == 1.2
    lines = report_lines({"single": j}, 0.5)
    assert "| side | threshold | on_object | near_wheelchair | near_walker | near_person | " \
        "near_other | away |" in lines
    assert any(line.startswith("| single | 0.500 | 3.000 | 0.000 | 1.000 | 0.000 | 0.000 | 1.500")
               for line in lines)

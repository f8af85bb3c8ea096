"""drow-eval calibrate-tracks: tags through the filters, the fit, and the command on a log."""

import json

import numpy as np
import pytest
import yaml
from scipy.special import expit

from drow_detect.data.ground_truth import GtObject
from drow_detect.data.region import Region
from drow_track.config import config_from_mapping
from evaluation.dont_care import without_dont_care
from evaluation.frames import DetArrays, EvalFrames, pooled
from evaluation.track_calibration import TrackSamples, fit_track_calibration, main
from tests.evaluation.eval_builders import annotations


def _tagged(xy, tags):
    xy = np.asarray(xy, dtype=float)
    k = len(xy)
    return DetArrays(xy, np.linspace(0.9, 0.5, k), ("person",) * k,
                     np.tile([0.0, 0.0, 1.0], (k, 1)), np.asarray(tags))


def test_tags_survive_the_region_and_dont_care_filters_in_order():
    d = _tagged([[1.0, 0.0], [3.0, 0.0], [1.0, 2.0], [8.0, 0.0]], [10, 11, 12, 13])
    # an unlabelled object at (3, 0) takes the detection there
    d = without_dont_care(d, [], [GtObject(7, "person", 3.0, 0.0)], 0.5)
    assert d.tag.tolist() == [10, 12, 13]
    box = Region(np.array([[0.0, -1.0], [5.0, -1.0], [5.0, 3.0], [0.0, 3.0]]))
    ann = annotations(0, {"person": [(1.0, 0.0)]})
    ef = EvalFrames.build(("person",), [("a", ann, d), ("b", ann, DetArrays.empty()),
                                        ("c", ann, _tagged([[2.0, 0.0]], [5]))], [box] * 3)
    assert ef.det_tag.tolist() == [10, 12, 5]          # (8, 0) lies outside the region
    assert ef.det_frame.tolist() == [0, 0, 2]
    assert pooled([ef, ef]).det_tag.tolist() == [10, 12, 5] * 2
    untagged = DetArrays(d.xy, d.score, d.cls, d.probs)  # one frame without tags: none at all
    assert EvalFrames.build(("person",), [("a", ann, untagged), ("c", ann, d)]).det_tag is None


def _samples(name, n, coef, rng):
    x = np.stack([rng.uniform(-12, 12, n), rng.integers(0, 2, n).astype(float),
                  rng.uniform(-4, 4, n)], axis=1)
    x[:, 2] *= x[:, 1]  # the score term exists only with a hit now
    y = (rng.random(n) < expit(x @ np.asarray(coef[:3]) + coef[3])).astype(float)
    return TrackSamples(name, x, y, None)  # type: ignore[arg-type]


def test_fit_recovers_known_coefficients():
    rng = np.random.default_rng(0)
    true = (0.15, 1.2, 0.4, -0.3)
    got = fit_track_calibration([_samples("a", 30000, true, rng)])
    np.testing.assert_allclose(got, true, atol=0.06)


def test_balanced_sources_weigh_the_same_whatever_their_size():
    """Cross-check: balancing equals the plain fit of the small source repeated to the large
    one's size."""
    rng = np.random.default_rng(1)
    big = _samples("big", 4000, (0.2, 1.0, 0.3, 0.5), rng)
    small = _samples("small", 400, (0.05, 0.5, 0.8, -0.5), rng)
    rep = TrackSamples("small10", np.tile(small.x, (10, 1)), np.tile(small.y, 10), None)
    np.testing.assert_allclose(fit_track_calibration([big, small]),
                               fit_track_calibration([big, rep], balance=False), atol=2e-3)
    assert not np.allclose(fit_track_calibration([big, small], balance=False),
                           fit_track_calibration([big, small]), atol=2e-3)


def test_fit_refuses_one_sided_data():
    s = TrackSamples("s", np.zeros((5, 3)), np.ones(5), None)
    with pytest.raises(ValueError, match="every one of the 5 tracks is right"):
        fit_track_calibration([s])
    with pytest.raises(ValueError, match="nothing to fit"):
        fit_track_calibration([TrackSamples("e", np.zeros((0, 3)), np.zeros(0), None)])


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    from evaluation.sim.cli import main as sim_main

    out = tmp_path_factory.mktemp("sim")
    assert sim_main(["--out", str(out), "--split", "val", "--scans", "150", "--seed", "8",
                     "--format", "mcap", "--quiet"]) == 0
    return next((out / "val").glob("*.mcap"))


def test_calibrate_tracks_on_a_log(sim_log, tmp_path):
    from evaluation.compare import main as compare_main

    out = tmp_path / "cal"
    assert main(["--data", str(sim_log), "--out", str(out), "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    (src,) = m["sources"]
    # the samples are exactly the tracks compare scores on the same scans
    cmp = tmp_path / "cmp"
    assert compare_main(["--data", str(sim_log), "--out", str(cmp), "--bootstrap", "0",
                         "--no-plots", "-q"]) == 0
    cm = json.loads((cmp / "metrics.json").read_text())
    assert src["tracks"] == cm["reliability"]["tracked"]["n_detections"] > 0
    # a logistic fit with a free intercept on one source: mean probability = share right
    rel = src["calibrated"]["reliability"]
    mean_p = sum(b["mean_score"] * b["n"] for b in rel["bins"] if b["n"]) / src["tracks"]
    assert mean_p == pytest.approx(src["right_share"], abs=2e-3)
    # the snippet is a valid tracker configuration holding the fitted coefficients
    snippet = yaml.safe_load((out / "confidence.yaml").read_text())
    cfg = config_from_mapping(snippet, "confidence.yaml")
    np.testing.assert_allclose(cfg.confidence.calibration, m["calibration"], atol=1e-6)
    assert (out / "reliability.png").stat().st_size > 0
    assert "Paste into the tracker YAML" in (out / "report.md").read_text()


def test_calibrate_tracks_refuses_mismatched_configs(sim_log, tmp_path, capsys):
    assert main(["--data", str(sim_log), str(sim_log), "--fusion-config", "a.yaml", "b.yaml",
                 "c.yaml", "--out", str(tmp_path / "o")]) == 2
    assert "one per --data (2), not 3" in capsys.readouterr().err


def test_calibrate_tracks_names_itself_on_a_folder_without_logs(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["--data", str(empty), "--out", str(tmp_path / "o")]) == 2
    assert "no MCAP logs in this folder (calibrate-tracks replays" in capsys.readouterr().err


def test_fit_features_reproduce_the_calibrated_trackers_confidence(sim_log):
    """Independent paths to one number: the features the fit reads from an uncalibrated run's
    published tracks, mapped by the coefficients, equal what the calibrated tracker reports."""
    from drow_detect.detector import Detector
    from drow_track.config import TrackerConfig
    from drow_track.scoring import confidence, published_features
    from evaluation.compare import run_log
    from fusion.config import FusionConfig

    fcfg = FusionConfig()
    det = Detector.load(precision="float32")
    cal = TrackerConfig()
    coef = np.asarray(cal.confidence.calibration)
    raw = run_log(sim_log, fcfg, det, cal.uncalibrated(), 0.02, gnn=False)
    got = run_log(sim_log, fcfg, det, cal, 0.02, gnn=False)
    n = 0
    for (s0, t0), (s1, t1) in zip(raw.published, got.published):
        assert s0 == s1 and [t.id for t in t0] == [t.id for t in t1]
        if t0:
            x = published_features(t0, s0, cal.uncalibrated())
            np.testing.assert_allclose(confidence(x @ coef[:3] + coef[3]),
                                       [t.confidence for t in t1], rtol=1e-9, atol=1e-12)
            n += len(t0)
    assert n > 50
    with pytest.raises(ValueError, match="uncalibrated tracker"):
        published_features(t1, s1, cal)

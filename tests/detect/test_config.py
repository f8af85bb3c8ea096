from pathlib import Path

import pytest

from drow_detect.config import DetectorConfig, default_config_path, load_detector_config
from drow_detect.yaml_config import ConfigError


def test_shipped_yaml_equals_defaults():
    assert load_detector_config() == DetectorConfig()
    assert default_config_path().is_file()


def test_paper_values():
    c = DetectorConfig()
    assert (c.cutout.window_width, c.cutout.n_samples, c.cutout.depth_clamp) == (1.66, 48, 1.0)
    assert c.cutout.padding_depth == 29.99
    assert c.network.dropout == 0.25
    assert c.voting.class_weights["background"] == 0.38
    assert c.voting.class_weights["wheelchair"] == 0.60
    assert c.voting.class_weights["walker"] == 0.49
    assert (c.voting.cell_size, c.voting.blur_sigma) == (0.1, 2.93)
    # the paper's radii, except walkers (0.4 m misses a rollator's tubes; see LabelConfig)
    assert c.labels.radius == {"wheelchair": 0.6, "walker": 0.75, "person": 0.35}
    assert c.n_outputs == 6


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "det.yaml"
    p.write_text(text)
    return p


def test_unknown_key_named(tmp_path):
    p = _write(tmp_path, "cutout:\n  window_widht: 1.0\n")
    with pytest.raises(ConfigError) as e:
        load_detector_config(p)
    assert str(p) in str(e.value) and "cutout.window_widht" in str(e.value)


def test_wrong_type_named(tmp_path):
    p = _write(tmp_path, "voting:\n  threshold: high\n")
    with pytest.raises(ConfigError) as e:
        load_detector_config(p)
    assert str(p) in str(e.value) and "voting.threshold" in str(e.value)
    p = _write(tmp_path, "cutout:\n  resampling: cubic\n")
    with pytest.raises(ConfigError, match="cutout.resampling"):
        load_detector_config(p)


def test_partial_file_and_class_set(tmp_path):
    p = _write(tmp_path, "classes: [wheelchair, walker]\ncutout:\n  resampling: area\n")
    c = load_detector_config(p)
    assert c.classes == ("wheelchair", "walker") and c.cutout.resampling == "area"
    assert c.n_outputs == 5
    with pytest.raises(ConfigError, match="unknown class"):
        load_detector_config(_write(tmp_path, "classes: [wheelchair, dog]\n"))
    with pytest.raises(ConfigError, match="class_weights"):
        load_detector_config(_write(tmp_path, "voting:\n  class_weights: {background: 1.0, walker: 1.0}\n"))


def test_frozen():
    c = DetectorConfig()
    with pytest.raises(Exception):
        c.cutout.n_samples = 10  # type: ignore[misc]

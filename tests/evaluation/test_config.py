"""The evaluation config: shipped YAML equals the defaults; bad keys and values are named."""

from __future__ import annotations

import pytest

from drow_detect.yaml_config import ConfigError
from evaluation.config import EvaluationConfig, default_config_path, load_evaluation_config


def test_defaults_equal_shipped_yaml():
    assert default_config_path().is_file()
    assert load_evaluation_config() == EvaluationConfig()
    assert load_evaluation_config(default_config_path()) == EvaluationConfig()


@pytest.mark.parametrize("text, key", [
    ("radiuses: [0.5]\n", "radiuses"),
    ("distance:\n  bin: 1.0\n", "distance.bin"),
    ("distance:\n  bin_m: -1\n", "distance.bin_m"),
    ("headline_radius: '0.5'\n", "headline_radius"),
    ("per_class: top2\n", "per_class"),
])
def test_bad_keys_name_file_and_key(tmp_path, text, key):
    p = tmp_path / "e.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_evaluation_config(p)
    assert str(p) in str(e.value) and f"key '{key}'" in str(e.value)


@pytest.mark.parametrize("text, words", [
    ("radii: [0.3]\n", "headline_radius 0.5 is not one of radii"),
    ("classes: [bicycle]\n", "classes must be distinct"),
    ("radii: [0.5, 0.5]\n", "must not repeat"),
])
def test_inconsistent_values_refused(tmp_path, text, words):
    p = tmp_path / "e.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=words):
        load_evaluation_config(p)


def test_non_finite_numbers_rejected_in_the_other_packages_configs(tmp_path):
    from drow_detect.config import load_detector_config
    from evaluation.sim.config import load_sim_config
    from fusion.config import load_fusion_config

    for load, text, key in ((load_fusion_config, "static_structure:\n  window_s: .inf\n",
                             "static_structure.window_s"),
                            (load_sim_config, "sensor:\n  mount_x: .nan\n", "sensor.mount_x"),
                            (load_detector_config, "voting:\n  threshold: .nan\n",
                             "voting.threshold")):
        p = tmp_path / f"{key}.yaml"
        p.write_text(text)
        with pytest.raises(ValueError) as e:
            load(p)
        assert str(p) in str(e.value) and key in str(e.value) and "finite" in str(e.value)

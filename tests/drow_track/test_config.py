import pytest

from drow_track.config import ConfigError, TrackerConfig, default_config_path, load_config


def test_yaml_equals_defaults():
    assert load_config(default_config_path()) == TrackerConfig()


def test_unknown_key_rejected_naming_file_and_key(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("association:\n  gate_chi2: 9.21\n  bogus: 1\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(p) in str(e.value) and "association.bogus" in str(e.value)


def test_wrong_type_rejected_naming_file_and_key(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("lifecycle:\n  mature_hits: many\n")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(p) in str(e.value) and "lifecycle.mature_hits" in str(e.value)


def test_integers_accepted_for_floats_and_frozen(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("motion:\n  accel_noise: 2\nclasses:\n  names: [wheelchair, walker]\n")
    cfg = load_config(p)
    assert cfg.motion.accel_noise == 2.0 and cfg.classes.names == ("wheelchair", "walker")
    with pytest.raises(Exception):
        cfg.motion.accel_noise = 3.0


def test_gnn_is_k_equals_one():
    g = TrackerConfig().gnn()
    assert g.association.k_best == 1 and g.association.max_hypotheses == 1


@pytest.mark.parametrize("text, key", [("motion:\n  accel_noise: .inf\n", "motion.accel_noise"),
                                       ("lifecycle:\n  confirm_score: .nan\n",
                                        "lifecycle.confirm_score")])
def test_non_finite_numbers_rejected_naming_file_and_key(tmp_path, text, key):
    """YAML's .inf and .nan are floats: without this the tracker wrote NaN covariances."""
    p = tmp_path / "t.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(p) in str(e.value) and key in str(e.value) and "finite" in str(e.value)


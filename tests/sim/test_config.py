"""Simulator config: defaults equal the shipped YAML; bad files are refused naming file and key."""

from pathlib import Path

import pytest
import yaml

from drow_detect.yaml_config import ConfigError, load_config
from evaluation.sim.config import SimConfig, default_config_path, load_sim_config

REPO = Path(__file__).resolve().parents[2]


def test_defaults_equal_shipped_yaml():
    assert load_config(SimConfig, REPO / "config" / "sim.yaml") == SimConfig()
    assert default_config_path() == REPO / "config" / "sim.yaml"
    assert load_sim_config() == SimConfig()


def _write(tmp_path, mutate) -> Path:
    data = yaml.safe_load((REPO / "config" / "sim.yaml").read_text())
    mutate(data)
    p = tmp_path / "sim.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_unknown_key_rejected(tmp_path):
    p = _write(tmp_path, lambda d: d["sensor"].update(beam_count=450))
    with pytest.raises(ConfigError) as e:
        load_sim_config(p)
    assert str(p) in str(e.value) and "sensor.beam_count" in str(e.value)


def test_wrong_type_rejected(tmp_path):
    p = _write(tmp_path, lambda d: d["agents"]["walker"].update(count="three"))
    with pytest.raises(ConfigError) as e:
        load_sim_config(p)
    assert str(p) in str(e.value) and "agents.walker.count" in str(e.value)
    p = _write(tmp_path, lambda d: d["protocol"].update(batch_size=100.5))
    with pytest.raises(ConfigError, match="protocol.batch_size"):
        load_sim_config(p)


def test_geometry_validated(tmp_path):
    p = _write(tmp_path, lambda d: d["sensor"].update(angle_increment_deg=0.0))
    with pytest.raises(ConfigError, match="sensor"):
        load_sim_config(p)

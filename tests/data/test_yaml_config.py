import pytest

from drow_detect.yaml_config import ConfigError, FrozenConfig, config_from_mapping, load_config


class Inner(FrozenConfig):
    sigma: float = 2.93


class Example(FrozenConfig):
    n: int = 48
    window: tuple[float, float] = (1.0, 2.0)
    name: str = "x"
    inner: Inner = Inner()


def test_yaml_lists_and_ints_accepted(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("n: 5\nwindow: [1, 3]\ninner:\n  sigma: 3\n")
    c = load_config(Example, p)
    assert c == Example(n=5, window=(1.0, 3.0), inner=Inner(sigma=3.0))
    with pytest.raises(Exception):
        c.n = 4  # frozen


@pytest.mark.parametrize("text, key", [
    ("nn: 5\n", "nn"),
    ("n: '5'\n", "n"),
    ("n: 5.5\n", "n"),
    ("inner:\n  sigmaa: 1.0\n", "inner.sigmaa"),
    ("inner:\n  sigma: abc\n", "inner.sigma"),
])
def test_unknown_keys_and_wrong_types_name_file_and_key(tmp_path, text, key):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(Example, p)
    assert str(p) in str(e.value) and f"key '{key}'" in str(e.value)


def test_section_and_malformed_yaml(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("detector:\n  n: 7\n")
    assert load_config(Example, p, section="detector").n == 7
    with pytest.raises(ConfigError, match="missing top-level section 'tracker'"):
        load_config(Example, p, section="tracker")
    p.write_text("n: [1,\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(Example, p)
    with pytest.raises(ConfigError, match="mapping"):
        config_from_mapping(Example, [1, 2], "src")

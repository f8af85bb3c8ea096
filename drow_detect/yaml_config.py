"""Typed, frozen configuration loaded from YAML, rejecting unknown keys and wrong types.

Every package's config is a pydantic model built on `FrozenConfig`; `load_config` reads a YAML
file into it and turns any problem into a `ConfigError` that names the file and the key.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """A configuration file or mapping is malformed; the message names the file and key."""


class FrozenConfig(BaseModel):
    """Base for config models: immutable, strict types, no unknown keys, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


C = TypeVar("C", bound=FrozenConfig)


def config_from_mapping(model: type[C], data: Any, source: str = "<mapping>") -> C:
    """Validate a plain mapping (as YAML gives) against `model`.

    Validation goes through JSON so that strict mode still accepts YAML lists for tuples and
    integers for floats, but rejects strings for numbers and unknown keys.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: top level must be a mapping, got {type(data).__name__}")
    try:
        text = json.dumps(data)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: value not representable as plain data: {exc}") from exc
    try:
        return model.model_validate_json(text, strict=True)
    except ValidationError as exc:
        problems = "; ".join(
            f"key '{'.'.join(str(p) for p in err['loc']) or '<root>'}': {err['msg']}"
            for err in exc.errors()
        )
        raise ConfigError(f"{source}: {problems}") from None


def load_config(model: type[C], path: str | Path, section: str | None = None) -> C:
    """Read YAML `path` (optionally one top-level `section` of it) into a frozen `model`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {exc.start}: "
                          f"{exc.reason})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    source = str(path)
    if section is not None:
        if not isinstance(data, dict) or section not in data:
            raise ConfigError(f"{path}: missing top-level section '{section}'")
        data, source = data[section], f"{path} [{section}]"
    return config_from_mapping(model, data, source)


def repo_config_dir() -> Path:
    """The `config/` folder of the source checkout (where the shipped YAML lives)."""
    return Path(__file__).resolve().parent.parent / "config"

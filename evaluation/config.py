"""Typed, frozen evaluation configuration; defaults equal `config/evaluation.yaml`.

R is a match radius (m): a detection matches a ground-truth centre at most R away. t is the
score threshold of the precision/recall-against-distance figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from drow_detect.data.ground_truth import CLASSES
from drow_detect.yaml_config import FrozenConfig, load_config, repo_config_dir


class DistanceConfig(FrozenConfig):
    """Precision/recall against the distance from the laser, at one threshold t."""

    bin_m: float = Field(1.0, gt=0)
    max_m: float = Field(15.0, gt=0)
    threshold: float | None = None


class EvaluationConfig(FrozenConfig):
    """The evaluation protocol (`config/evaluation.yaml`)."""

    radii: tuple[float, ...] = (0.1, 0.3, 0.5, 0.7, 0.9)
    headline_radius: float = 0.5
    classes: tuple[str, ...] = CLASSES
    per_class: Literal["all", "argmax"] = "all"
    distance: DistanceConfig = DistanceConfig()
    stamp_tolerance_s: float = Field(0.001, ge=0)
    detector_batch_scans: int = Field(64, ge=1)

    @model_validator(mode="after")
    def _check(self) -> "EvaluationConfig":
        if not self.radii or any(r <= 0 for r in self.radii):
            raise ValueError("radii must be a non-empty list of positive numbers")
        if len(set(self.radii)) != len(self.radii):
            raise ValueError("radii must not repeat")
        if self.headline_radius not in self.radii:
            raise ValueError(f"headline_radius {self.headline_radius} is not one of radii")
        unknown = [c for c in self.classes if c not in CLASSES]
        if unknown or not self.classes or len(set(self.classes)) != len(self.classes):
            raise ValueError(f"classes must be distinct names of {list(CLASSES)}, "
                             f"got {list(self.classes)}")
        return self


def default_config_path() -> Path:
    """The shipped `config/evaluation.yaml` of the source checkout."""
    return repo_config_dir() / "evaluation.yaml"


def load_evaluation_config(path: str | Path | None = None) -> EvaluationConfig:
    """Load `path` (default: the shipped YAML, or the built-in defaults without it)."""
    if path is None:
        path = default_config_path()
        if not path.exists():
            return EvaluationConfig()
    return load_config(EvaluationConfig, path)

"""One detected object, as the detector gives it and a detections JSON line holds it (no torch).

`Detection` is the detector's output value (`drow_detect.detector.Detector` makes them; this
module needs no torch, so readers of detection files do not load the network code).
`Detection.from_json` is the one check of a detections line's entry, which every reader of the
format goes through (`drow_detect.detections_io`): numbers must be numbers (not strings or
booleans) and finite, the score and every belief in [0, 1], the class a string of the configured
class set and the beliefs an object over such classes; an error names the field.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from drow_detect.data.ground_truth import CLASSES


class UnknownClassError(ValueError):
    """A detection of a class outside the configured set (a reader may drop it instead)."""


def json_number(v: Any, where: str) -> float:
    """`v` (a decoded JSON value) as a finite float; ValueError naming `where` otherwise (a
    string, a boolean, NaN/inf, an integer beyond the float range)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the float range
        raise ValueError(f"{where} must be a finite number, got an integer of "
                         f"{len(str(abs(v)))} digits") from None
    if not math.isfinite(x):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    return x


def _belief(v: Any, where: str) -> float:
    x = json_number(v, where)
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"{where} must be in [0, 1], got {x}")
    return x


# The common case (a float, in range) is checked inline below, without building the field's
# name for a message that is not needed: reading a detections file is mostly these checks.


@dataclass(frozen=True)
class Detection:
    """One detected object: centre (m; laser frame as the detector gives it), score in [0, 1],
    class and class beliefs (may be empty: then the class is all that is known)."""

    x: float
    y: float
    score: float
    cls: str
    probs: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"x": self.x, "y": self.y, "score": self.score, "class": self.cls,
                "probs": dict(self.probs)}

    @classmethod
    def from_json(cls, d: Any, classes: Sequence[str] = CLASSES,
                  where: str = "detection") -> "Detection":
        """From a detections line's entry, checked (see the module doc); errors are ValueErrors
        that start with `where`, and a class (or belief) outside `classes` is an
        `UnknownClassError`, raised only when the entry is otherwise good."""
        if not isinstance(d, dict):
            raise ValueError(f"{where} must be an object")
        for key in ("x", "y", "score"):
            if key not in d:
                raise ValueError(f"{where} misses '{key}'")
        x, y, score = d["x"], d["y"], d["score"]
        if not (type(x) is float and math.isfinite(x)):
            x = json_number(x, f"{where}.x")
        if not (type(y) is float and math.isfinite(y)):
            y = json_number(y, f"{where}.y")
        if not (type(score) is float and 0.0 <= score <= 1.0):
            score = _belief(score, f"{where}.score")
        raw = d.get("probs", {})
        if not isinstance(raw, dict):
            raise ValueError(f"{where}.probs must be an object (class -> probability)")
        probs = {}
        for k, v in raw.items():
            probs[k] = (v if type(v) is float and 0.0 <= v <= 1.0
                        else _belief(v, f"{where}.probs.{k}"))
        if "class" not in d:
            raise ValueError(f"{where} misses 'class'")
        name = d["class"]
        if not isinstance(name, str):
            raise ValueError(f"{where}.class must be a string, got {name!r}")
        if name not in classes:
            raise UnknownClassError(f"{where} has class '{name}' not in the configured classes "
                                    f"{list(classes)}")
        unknown = [k for k in probs if k not in classes]
        if unknown:
            raise UnknownClassError(f"{where}.probs has class '{unknown[0]}' not in the "
                                    f"configured classes {list(classes)}")
        return cls(x, y, score, name, probs)

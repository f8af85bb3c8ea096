"""Ground-truth values shared by the simulator, the data formats and the evaluation.

`GtObject` is one object at one scan (laser frame, metres, m/s); `Annotations` are the DROW
protocol's per-class centres on an annotated scan. Class names, never numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

CLASSES: tuple[str, ...] = ("wheelchair", "walker", "person")
"""All class names this project knows, in the DROW file order (.wc, .wa, .wp)."""

CLASS_FILE_SUFFIX: dict[str, str] = {"wheelchair": ".wc", "walker": ".wa", "person": ".wp"}


def check_class(name: str, where: str = "") -> str:
    """Return `name` if it is a known class name, else raise naming `where`."""
    if name not in CLASSES:
        raise ValueError(f"{where}unknown class '{name}' (known: {', '.join(CLASSES)})")
    return name


@dataclass(frozen=True)
class GtObject:
    """One ground-truth object on one scan: identity, class, position and velocity (laser frame),
    and where the source knows it (the simulator) how many beams returned from it."""

    id: int
    cls: str
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    returns: int | None = None

    def __post_init__(self) -> None:
        check_class(self.cls)
        for name in ("x", "y", "vx", "vy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"GtObject {self.id}: {name} is not finite")

    @property
    def polar(self) -> tuple[float, float]:
        """(r, phi) with phi counter-clockwise from x, as in the DROW annotation files."""
        return math.hypot(self.x, self.y), math.atan2(self.y, self.x)

    def to_json(self) -> dict:
        d = {"id": self.id, "class": self.cls, "x": self.x, "y": self.y,
             "vx": self.vx, "vy": self.vy}
        if self.returns is not None:
            d["returns"] = self.returns
        return d

    @classmethod
    def from_json(cls, d: dict) -> "GtObject":
        n = d.get("returns")
        return cls(int(d["id"]), str(d["class"]), float(d["x"]), float(d["y"]),
                   float(d.get("vx", 0.0)), float(d.get("vy", 0.0)),
                   None if n is None else int(n))


@dataclass(frozen=True)
class GtFrame:
    """The full ground truth of one scan (every object, annotated scan or not).

    `objects` are the labelled ones; `unlabelled` are objects that exist in the laser's view but
    are not labelled (fewer returns than the labelling needs: occluded, far): "don't care" for
    scoring, neither a miss nor a false positive where something is reported on them."""

    seq: int
    t: float
    objects: tuple[GtObject, ...] = ()
    unlabelled: tuple[GtObject, ...] = ()

    def to_json(self) -> dict:
        d = {"seq": self.seq, "t": self.t, "objects": [o.to_json() for o in self.objects]}
        if self.unlabelled:
            d["unlabelled"] = [o.to_json() for o in self.unlabelled]
        return d

    @classmethod
    def from_json(cls, d: dict) -> "GtFrame":
        return cls(int(d["seq"]), float(d["t"]),
                   tuple(GtObject.from_json(o) for o in d.get("objects", [])),
                   tuple(GtObject.from_json(o) for o in d.get("unlabelled", [])))


@dataclass(frozen=True)
class Annotations:
    """DROW-protocol annotations of one annotated scan: per class an (k, 2) array of (r, phi).

    An annotated empty scan has every class present with zero rows; a class absent from
    `centres` was not annotated (e.g. an old release without a .wp file).
    """

    seq: int
    centres: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, arr in self.centres.items():
            check_class(name, f"annotations of seq {self.seq}: ")
            a = np.asarray(arr, dtype=np.float64).reshape(-1, 2)
            self.centres[name] = a

    def xy(self, cls: str) -> np.ndarray:
        """Centres of one class as (k, 2) Cartesian points in the laser frame."""
        rp = self.centres.get(cls, np.zeros((0, 2)))
        return np.stack([rp[:, 0] * np.cos(rp[:, 1]), rp[:, 0] * np.sin(rp[:, 1])], axis=1)

    @classmethod
    def from_objects(cls, seq: int, objects: tuple[GtObject, ...] | list[GtObject],
                     classes: tuple[str, ...] = CLASSES) -> "Annotations":
        """Annotations of a scan from its full ground truth (centres in polar form)."""
        centres = {c: np.array([o.polar for o in objects if o.cls == c], dtype=np.float64)
                   .reshape(-1, 2) for c in classes}
        return cls(seq, centres)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Annotations):
            return NotImplemented
        return (self.seq == other.seq and self.centres.keys() == other.centres.keys()
                and all(np.allclose(self.centres[k], other.centres[k], atol=1e-9, rtol=0)
                        and self.centres[k].shape == other.centres[k].shape
                        for k in self.centres))

    __hash__ = None  # type: ignore[assignment]

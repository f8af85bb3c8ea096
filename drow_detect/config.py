"""Typed configuration of the DROW detector: cutout, network, labels, voting, inference.

Defaults equal the shipped ``config/detector.yaml``; the paper's symbols are l, n, H (cutout),
T, w_c, sigma (voting). `load_detector_config` reads the YAML and rejects unknown keys and wrong
types with a `ConfigError` naming the file and the key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from drow_detect.data.ground_truth import CLASSES
from drow_detect.yaml_config import FrozenConfig, load_config, repo_config_dir

BACKGROUND = "background"
"""Name of the background output (index 0 of the class logits)."""


class CutoutConfig(FrozenConfig):
    """Preprocessing of one window per beam (paper: l, n, H)."""

    window_width: float = Field(1.66, gt=0)
    """l: real-world width (m) of the window around each beam."""
    n_samples: int = Field(48, ge=2)
    """n: samples per window."""
    depth_clamp: float = Field(1.0, gt=0)
    """H: window values are clamped to [r - H, r + H] (m) and divided by H."""
    padding_depth: float = Field(29.99, gt=0)
    """Depth (m) used for no-return beams and for samples outside the field of view."""
    resampling: Literal["linear", "area"] = "linear"
    """linear: interpolate between beams; area: average the beams in each sample's bin when the
    window spans more beams than samples (linear otherwise)."""
    centre: bool = True
    """Subtract the centre beam's depth r (ablation switch)."""
    clamp: bool = True
    """Clamp to [r - H, r + H] (ablation switch)."""
    fixed_angular_window: bool = False
    """Ablation: no resampling; the window is the n beams around the beam, whatever r is."""
    raw: bool = False
    """Ablation: raw depths in metres (no clamp, no centring, no division by H)."""


class TemporalConfig(FrozenConfig):
    """Temporal input (not in the seed paper; its follow-up and DR-SPAAM's DROW3 baseline): past
    scans, moved into the current laser frame with odometry, as extra input channels.

    Each window then has `scans` channels: the current scan's cutout, then the same window
    (same angles, same centre depth r) cut from the scans `stride`, 2 `stride`, ... scans back,
    each re-projected into the current laser frame. 1 is the paper's single-scan detector."""

    scans: int = Field(1, ge=1, le=16)
    """Scans per input, the current one included (1: single-scan DROW, no odometry needed)."""
    stride: int = Field(1, ge=1)
    """Take every stride-th earlier scan."""
    laser_mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """(x, y, yaw in rad) of the laser in the frame odometry gives (base_link), to turn odometry
    poses into laser poses when the data give base poses (DROW .odom2, /odom)."""
    max_gap_s: float = Field(1.0, gt=0)
    """A past scan more than this older than the scan before it breaks the history (a gap)."""
    max_jump_m: float = Field(1.0, gt=0)
    """Odometry moving more than this between consecutive scans breaks the history (a jump)."""
    max_turn_deg: float = Field(45.0, gt=0)
    """Odometry turning more than this between consecutive scans breaks the history (a jump)."""

    @field_validator("laser_mount")
    @classmethod
    def _finite_mount(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"laser_mount must be finite (x, y, yaw), got {list(v)}")
        return v


class NetworkConfig(FrozenConfig):
    """The paper's 1-D CNN (or, for the ablation study, an MLP over the same windows)."""

    architecture: Literal["cnn", "mlp"] = "cnn"
    """cnn: the paper's network; mlp: fully connected layers in its place (ablation)."""
    dropout: float = Field(0.25, ge=0, lt=1)
    """Dropout probability after each hidden layer (training only)."""
    batch_norm_eps: float = Field(1e-5, gt=0)
    mlp_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the MLP (architecture: mlp only)."""
    offsets: Literal["shared", "per_class"] = "shared"
    """shared: one (dx, dy) per window (the paper); per_class: one per class, each class voting
    at its own centre (a window on a walker user's legs points at the walker's frame as a
    walker and at the legs as a person, instead of between the two)."""


class LabelConfig(FrozenConfig):
    """Training labels: a window takes the class of the closest centre within its class radius."""

    radius: dict[str, float] = {"wheelchair": 0.6, "walker": 0.75, "person": 0.35}
    """Per-class association radius (m) between the beam's point and an annotated centre.

    The paper uses 0.4 m for walkers. On the simulator, the returns of a walker (its four tubes
    and its user's legs behind the frame) lie 0.47 m (median) to 0.69 m (99th percentile) from
    the frame centre: 0.4 m labels 5 % of them, 0.6 m leaves the user's legs (17 %) as
    background, where the network then learns them as person-like clutter; 0.75 m covers them."""


class VotingConfig(FrozenConfig):
    """Votes -> grids -> blur -> local maxima (paper: T, w_c, sigma)."""

    threshold: float = Field(0.5, ge=0, lt=1)
    """T: a window votes when its object probability 1 - p(background) exceeds T."""
    class_weights: dict[str, float] = {
        BACKGROUND: 0.38, "wheelchair": 0.60, "walker": 0.49, "person": 0.49}
    """w_c: class vote weights, renormalised w_c p(c) / sum_i w_i p(i) over background + classes."""
    cell_size: float = Field(0.1, gt=0)
    """Grid cell size (m)."""
    blur_sigma: float = Field(2.93, gt=0)
    """sigma: Gaussian blur of the vote grids, in cells."""
    blur_truncate: float = Field(4.0, gt=0)
    """The blur kernel reaches out to round(truncate * sigma) cells (scipy's `truncate`)."""
    nms_size: int = Field(3, ge=1)
    """Side (cells) of the square neighbourhood a local maximum must dominate."""
    min_peak: float = Field(0.5, ge=0)
    """Smallest blurred agnostic value (in votes: a lone vote of weight 1 peaks at 1) to detect."""
    score_scale: float = Field(5.0, gt=0)
    """Detection score = 1 - exp(-v / score_scale), v the blurred agnostic value in votes."""
    skip_no_return: bool = True
    """Windows centred on a no-return beam are not run and never vote (their label is always
    background: no annotated centre lies within a label radius of the padding depth)."""
    refine_peaks: bool = True
    """Not in the paper (detections at the cell centre): a detection sits at the sub-cell maximum
    of a Gaussian fitted through the peak and its neighbours along each axis, so its position
    does not jump by a cell when the votes move a little (another laser, another resolution)."""
    reference_increment_deg: float = Field(0.5, ge=0)
    """Not in the paper: each vote weighs |angle_increment| / this, the angle its beam covers, so
    an object gets the same evidence from a 0.25 deg as from a 1 deg laser and a score means the
    same on every laser (0.5: DROW's S300, whose votes keep weight 1); 0: every vote weighs 1."""


class CalibrationConfig(FrozenConfig):
    """Scores that mean what they say (not in the paper; `drow_detect.calibration`).

    For a detection of class c (its most probable class) with voting score s and class belief
    p_c, the published score is q = sigmoid(a_c logit(s) + b_c log(p_c) + c_c): the probability
    that a real object of class c is there, fitted on tuning data (`drow-eval calibrate`).
    A class without coefficients keeps its voting score s. `thresholds` are the operating points
    (the peak-F1 threshold of each class on the tuning data) that published detections use;
    the tracker takes every detection with its score."""

    coefficients: dict[str, tuple[float, float, float]] = {}
    """Per class (a_c, b_c, c_c) of the logistic map; empty: uncalibrated."""
    thresholds: dict[str, float] = {}
    """Per class, the least published score (a class without one: every detection)."""
    fitted_on: tuple[str, ...] = ()
    """The data the coefficients and thresholds were fitted on (provenance only)."""

    @field_validator("thresholds")
    @classmethod
    def _unit_thresholds(cls, v: dict[str, float]) -> dict[str, float]:
        bad = {k: t for k, t in v.items() if not 0.0 <= t <= 1.0}
        if bad:
            raise ValueError(f"operating thresholds must lie in [0, 1], got {bad}")
        return v

    @field_validator("coefficients")
    @classmethod
    def _finite_coefficients(cls, v: dict[str, tuple[float, float, float]]
                             ) -> dict[str, tuple[float, float, float]]:
        bad = [k for k, abc in v.items() if not all(math.isfinite(x) for x in abc)]
        if bad:
            raise ValueError(f"calibration coefficients of {bad} are not finite")
        falling = {k: abc[:2] for k, abc in v.items() if abc[0] < 0 or abc[1] < 0}
        if falling:
            raise ValueError(f"calibration coefficients a and b must be >= 0 (a higher voting "
                             f"score or class belief never lowers the published score), got "
                             f"(a, b) {falling}")
        return v


class InferenceConfig(FrozenConfig):
    """How the network is run (never changes results beyond float tolerance; bfloat16 beyond
    float32's, see `precision`)."""

    fast: bool = True
    """Batch-norm folded into the convolutions and a frozen channels-last GEMM network."""
    precision: Literal["float32", "bfloat16", "auto"] = "float32"
    """Arithmetic of the fast network's big convolutions: bfloat16 is ~3x faster on CPUs with
    AMX tiles and moves logits by ~1 % (scores by ~1e-3); auto = bfloat16 where AMX is present,
    else float32. float32 is the reference (the model card's numbers)."""
    num_threads: int = Field(0, ge=0)
    """torch intra-op threads to set when a Detector is built; 0 leaves torch's setting."""
    max_batch_windows: int = Field(8192, ge=1)
    """Windows per network call (bounds memory when many scans are batched)."""
    max_beams: int = Field(8192, ge=1)
    """Scans with more beams are refused (bounded time per scan: a 100,000-beam message from a
    faulty driver would take seconds); real 2D lasers have at most a few thousand."""


class DetectorConfig(FrozenConfig):
    """The whole detector: class set and every stage's section."""

    classes: tuple[str, ...] = ("wheelchair", "walker", "person")
    """Detected classes, in output order (after the background logit)."""
    cutout: CutoutConfig = CutoutConfig()
    temporal: TemporalConfig = TemporalConfig()
    network: NetworkConfig = NetworkConfig()
    labels: LabelConfig = LabelConfig()
    voting: VotingConfig = VotingConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    inference: InferenceConfig = InferenceConfig()

    @field_validator("classes")
    @classmethod
    def _known_unique_classes(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("at least one class is needed")
        unknown = [c for c in v if c not in CLASSES]
        if unknown:
            raise ValueError(f"unknown class(es) {unknown} (known: {', '.join(CLASSES)})")
        if len(set(v)) != len(v):
            raise ValueError(f"classes repeat: {list(v)}")
        return v

    @model_validator(mode="after")
    def _sections_cover_classes(self) -> "DetectorConfig":
        missing = [c for c in self.classes if c not in self.labels.radius]
        if missing:
            raise ValueError(f"key 'labels.radius' lacks class(es) {missing}")
        needed = (BACKGROUND, *self.classes)
        missing = [c for c in needed if c not in self.voting.class_weights]
        if missing:
            raise ValueError(f"key 'voting.class_weights' lacks {missing}")
        cal = self.calibration
        unknown = sorted((set(cal.coefficients) | set(cal.thresholds)) - set(self.classes))
        if unknown:
            raise ValueError(f"key 'calibration' names class(es) {unknown} outside 'classes' "
                             f"{list(self.classes)}")
        return self

    @property
    def n_outputs(self) -> int:
        """Network outputs per window: background + classes logits, then dx, dy (one pair, or
        one per class with `network.offsets: per_class`)."""
        return 1 + len(self.classes) + 2 * self.offset_sets

    @property
    def offset_sets(self) -> int:
        """Offset pairs per window: 1, or one per class (`network.offsets: per_class`)."""
        return len(self.classes) if self.network.offsets == "per_class" else 1


def default_config_path() -> Path:
    """The shipped YAML: ``config/detector.yaml`` of the checkout."""
    return repo_config_dir() / "detector.yaml"


def load_detector_config(path: str | Path | None = None) -> DetectorConfig:
    """Read a detector YAML (default: the shipped one) into a frozen `DetectorConfig`."""
    return load_config(DetectorConfig, default_config_path() if path is None else path)

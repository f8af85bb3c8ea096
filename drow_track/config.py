"""Typed, frozen tracker configuration; defaults equal `config/tracker.yaml`.

The loader follows the project pattern (strict pydantic, unknown keys refused, every error names
the file and the key) without importing `drow_detect`, which the dependency rule forbids.
Symbols: P_D detection probability, lambda_FA clutter density, lambda_B birth density, q the
white-noise acceleration spectral density, R = sigma_r^2 I the measurement noise, N the N-scan depth.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

DEFAULT_CLASSES = ("wheelchair", "walker", "person")


class ConfigError(ValueError):
    """A configuration file or mapping is malformed; the message names the file and key."""


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class MotionConfig(_Frozen):
    """Kalman motion models (state x = [x, y, vx, vy] in odom)."""

    model: Literal["cv", "imm"] = "imm"
    accel_noise: float = Field(1.0, gt=0)  # q, m^2/s^3
    measurement_std: float = Field(0.1, gt=0)  # sigma_r, m
    init_velocity_std: float = Field(1.0, gt=0)  # m/s
    stationary_position_noise: float = Field(0.01, gt=0)  # q_s, m^2/s
    stationary_velocity_std: float = Field(0.05, gt=0)  # m/s
    sojourn_cv_s: float = Field(4.0, gt=0)  # tau_cv, s
    sojourn_stationary_s: float = Field(4.0, gt=0)  # tau_st, s
    init_stationary_prob: float = Field(0.5, ge=0, le=1)  # mu_st at birth
    max_dt: float = Field(2.0, gt=0)  # s


class AssociationConfig(_Frozen):
    """Gating, track-score densities and the multi-hypothesis search."""

    gate_chi2: float = Field(9.21, gt=0)  # chi-square 99 %, 2 dof
    gate_euclid: float = Field(1.0, gt=0)  # m
    detection_prob: float = Field(0.9, gt=0, lt=1)  # P_D
    occluded_detection_prob: float = Field(0.05, gt=0, lt=1)  # P_D behind a nearer track
    occluder_half_width: float = Field(0.35, gt=0)  # w, m
    clutter_density: float = Field(0.02, gt=0)  # lambda_FA, 1/m^2 per scan
    birth_density: float = Field(0.005, gt=0)  # lambda_B, 1/m^2 per scan
    min_detection_score: float = Field(0.25, ge=0, le=1)  # tuned on simulated validation logs
    score_llr_weight: float = Field(0.0, ge=0)  # w_s: each hit adds w_s clip(logit s - logit prior)
    class_llr_weight: float = Field(0.0, ge=0)  # w_c: each hit adds w_c scoring.class_llr
    k_best: int = Field(4, ge=1)  # k
    max_hypotheses: int = Field(8, ge=1)
    prune_log_ratio: float = Field(7.0, gt=0)
    n_scan: int = Field(3, ge=1)  # N
    max_gate_detections: int = Field(8, ge=1)  # per hypothesis: the nearest this many gated detections
    max_cluster_tracks: int = Field(16, ge=1)  # above this (or the next cap): GNN, not Murty
    max_cluster_detections: int = Field(32, ge=1)
    max_murty_tracks: int = Field(256, ge=1)  # per step, over all Murty clusters; then GNN

    @property
    def gate_prob(self) -> float:
        """P_G, the probability mass inside the chi-square gate for 2 dof: 1 - exp(-g/2)."""
        return 1.0 - math.exp(-self.gate_chi2 / 2.0)


class LifecycleConfig(_Frozen):
    """Confirmation, coasting and deletion."""

    confirm_mode: Literal["score", "m_of_n"] = "score"
    confirm_score: float = 6.0
    confirm_m: int = Field(3, ge=1)
    confirm_n: int = Field(4, ge=1, le=32)
    # A hit by a detection scored at least this confirms a track at once, its birth included,
    # unless a confirmed track gates that detection
    # (the detector's calibrated score is about the probability that the object is real); such a
    # track coasts, is published and occludes as any confirmed one. None: off.
    confirm_detection_score: float | None = Field(None, gt=0, le=1)
    # Start-up: for warmup_s after the tracker's first scan, or after a step longer than
    # warmup_gap_s (the scans stopped), a detection scored at least warmup_confirm_score
    # confirms as confirm_detection_score does (not beside a confirmed track, such as a mature
    # one that coasted through the gap): every object then in view is new to the tracker, and
    # the scans its score needs would leave a planner blind. None: off.
    warmup_s: float | None = Field(0.5, gt=0)
    warmup_gap_s: float = Field(1.0, gt=0)
    warmup_confirm_score: float = Field(0.5, gt=0, le=1)
    score_cap: float = 12.0
    # Reported confidence only (not association or confirmation): each hit also adds
    # w * clip(logit(s) - logit(prior), +-clip) of its detection's score s, so tracks fed by
    # weak detections rank below tracks fed by strong ones (the LLR alone saturates for both).
    score_evidence_weight: float = Field(1.0, ge=0)
    score_evidence_prior: float = Field(0.5, gt=0, lt=1)
    score_evidence_clip: float = Field(4.0, gt=0)
    # The existence survives one second with this probability (IPDA's p_S, per second so that
    # one laser or several, 7.5 Hz or 13 Hz, decay alike): a step of dt seconds keeps p ** dt.
    score_evidence_survival_per_s: float = Field(0.5, gt=0, le=1)
    tentative_score_drop: float = Field(4.0, gt=0)
    confirmed_score_drop: float = Field(60.0, gt=0)
    coast_young_s: float = Field(0.6, gt=0)
    coast_mature_s: float = Field(2.0, gt=0)
    coast_tentative_s: float = Field(0.25, gt=0)  # in scans of scan_period_s: a slower laser stretches it
    # until the lasers' periods are measured (Tracker.scan_period / gap_period): h's period,
    # and a gap of k periods counts k - 1 misses
    scan_period_s: float = Field(0.077, gt=0)
    mature_hits: int = Field(15, ge=1)
    max_position_std: float = Field(1.5, gt=0)  # m

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data: Any) -> Any:
        if isinstance(data, dict) and "score_evidence_survival" in data:
            raise ValueError("score_evidence_survival (per scan) was replaced by "
                             "score_evidence_survival_per_s (per second: a per-scan p at "
                             "period T is p ** (1 / T) per second)")
        return data

    @model_validator(mode="after")
    def _m_le_n(self) -> "LifecycleConfig":
        if self.confirm_m > self.confirm_n:
            raise ValueError("confirm_m must not exceed confirm_n")
        return self


class ClassConfig(_Frozen):
    """Per-track class posterior."""

    names: tuple[str, ...] = DEFAULT_CLASSES
    prob_floor: float = Field(0.02, gt=0, lt=1)
    forgetting: float = Field(0.02, ge=0, lt=1)

    @model_validator(mode="after")
    def _unique(self) -> "ClassConfig":
        if not self.names or len(set(self.names)) != len(self.names):
            raise ValueError("names must be a non-empty list of distinct class names")
        return self


class ConfidenceConfig(_Frozen):
    """What a reported track's `confidence` is.

    `calibration` (a, b, c, d), fitted by `drow-eval calibrate-tracks` on tuning data:
    confidence = sigmoid(a E + b h + c h logit(s) + d), a probability that the track is a real
    object now. E: the track's existence evidence, a log-odds (its LLR capped at
    `lifecycle.score_cap` plus its detections' score log-odds, decayed over time;
    `lifecycle.score_evidence_*`), clipped to +-score_cap; h: 1 when the track took a detection
    less than 0.75 of the slowest laser's measured scan period ago (`Tracker.scan_period`;
    `lifecycle.scan_period_s` until measured. One laser: its latest scan; with several, the
    other lasers' scans in between do not unsee it; `scoring.seen_now`), else 0; s: that
    detection's score (log-odds clipped to +-`lifecycle.score_evidence_clip`). None: sigmoid(E),
    which ranks tracks but is not calibrated. The coefficients are >= 0, so the confidence never
    falls with more evidence or a better detection. The fit sees published (confirmed and
    coasting) tracks only; tentative tracks, where a caller asks for them, get the same map. The
    default is the one `config/tracker.yaml` holds (fitted on the simulator's validation logs
    and the real tuning file).
    """

    calibration: tuple[float, float, float, float] | None = (0.105853, 1.5603, 0.0,
                                                             1.230345)

    @field_validator("calibration")
    @classmethod
    def _monotone(cls, c: tuple[float, float, float, float] | None
                  ) -> tuple[float, float, float, float] | None:
        if c is not None:
            if not all(math.isfinite(v) for v in c):
                raise ValueError("calibration coefficients must be finite")
            if min(c[:3]) < 0:
                raise ValueError("calibration coefficients a, b and c must be >= 0")
        return c


class TrackerConfig(_Frozen):
    """The whole tracker configuration."""

    motion: MotionConfig = MotionConfig()
    association: AssociationConfig = AssociationConfig()
    lifecycle: LifecycleConfig = LifecycleConfig()
    classes: ClassConfig = ClassConfig()
    confidence: ConfidenceConfig = ConfidenceConfig()

    def uncalibrated(self) -> "TrackerConfig":
        """The same configuration reporting sigmoid(E) (what `calibrate-tracks` fits on)."""
        return self.model_copy(update={"confidence": ConfidenceConfig(calibration=None)})

    def gnn(self) -> "TrackerConfig":
        """The same configuration as a global-nearest-neighbour tracker (k = 1, one hypothesis)."""
        assoc = self.association.model_copy(update={"k_best": 1, "max_hypotheses": 1})
        return self.model_copy(update={"association": assoc})


def config_from_mapping(data: Any, source: str = "<mapping>") -> TrackerConfig:
    """Validate a plain mapping (as YAML gives); errors name `source` and the key."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: top level must be a mapping, got {type(data).__name__}")
    try:
        text = json.dumps(data)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: value not representable as plain data: {exc}") from exc
    try:
        return TrackerConfig.model_validate_json(text, strict=True)
    except ValidationError as exc:
        problems = "; ".join(
            f"key '{'.'.join(str(p) for p in err['loc']) or '<root>'}': {err['msg']}"
            for err in exc.errors()
        )
        raise ConfigError(f"{source}: {problems}") from None


def load_config(path: str | Path) -> TrackerConfig:
    """Read a tracker YAML file into a frozen `TrackerConfig`."""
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
    return config_from_mapping(data, str(path))


def default_config_path() -> Path:
    """`config/tracker.yaml` of the source checkout."""
    return Path(__file__).resolve().parent.parent / "config" / "tracker.yaml"

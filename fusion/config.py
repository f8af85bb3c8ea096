"""Typed configuration of the perception pipeline (defaults equal the shipped ``config/fusion.yaml``).

One config names the lasers (their LaserScan topics and, where a log has no ``/tf_static``, their
mounts on the robot), where odometry comes from, the detector model and the tracker config.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from drow_detect.yaml_config import FrozenConfig, load_config, repo_config_dir


class LaserConfig(FrozenConfig):
    """One laser: its LaserScan topic and, optionally, its mount on the robot base."""

    topic: str
    """The LaserScan topic; also the laser's name in counters and warnings."""
    mount: tuple[float, float, float] | None = None
    """(x, y, yaw in rad) of the laser in the base frame; None: from the log's /tf_static or /tf
    (base frame -> the scans' frame_id). Given, it overrides the log's."""

    mask_deg: tuple[tuple[float, float], ...] = ()
    """Beam-angle intervals [from, to] (degrees, in this laser's own frame) that see only the
    robot's own body (a pillar, a bumper, a cable): their returns are read as no return."""

    @field_validator("mount")
    @classmethod
    def _finite(cls, v: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if v is not None and not all(math.isfinite(x) for x in v):
            raise ValueError(f"mount must be finite (x, y, yaw), got {list(v)}")
        return v

    @field_validator("mask_deg")
    @classmethod
    def _intervals(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        for lo, hi in v:
            if not (math.isfinite(lo) and math.isfinite(hi) and -360.0 <= lo < hi <= 360.0):
                raise ValueError(f"mask_deg intervals must be [from, to] with from < to, in "
                                 f"[-360, 360] degrees, got [{lo}, {hi}]")
        return v


class ScanMatchConfig(FrozenConfig):
    """Laser odometry (`fusion.scan_odometry`): the robot's motion from one laser's scans, each
    matched (point-to-line ICP) onto a recent reference scan of the same laser."""

    topic: str | None = None
    """The laser whose scans give the motion; None: the first of `lasers` (with none listed,
    the log's only LaserScan topic). It needs a mount, like every laser."""
    min_range_m: float = Field(0.1, ge=0)
    max_range_m: float = Field(15.0, gt=0)
    """Returns outside [min_range_m, max_range_m] are not matched (far points are sparse)."""
    min_points: int = Field(40, ge=10)
    """A scan with fewer returns in range gives no motion (counted, never guessed)."""
    keyframe_m: float = Field(0.3, gt=0)
    """A scan becomes the new reference once the laser has moved this far from the last one ..."""
    keyframe_deg: float = Field(10.0, gt=0)
    """... or turned this far. A standing robot keeps its first reference: no drift at all."""
    gates_m: tuple[float, ...] = (0.5, 0.3, 0.15, 0.08)
    """ICP stages (correspondence gates, m, shrinking), from the predicted pose."""
    inlier_m: float = Field(0.1, gt=0)
    min_inlier_fraction: float = Field(0.5, gt=0, le=1)
    """A match putting fewer of the scan's returns (in range) within `inlier_m` of one of the
    reference's is refused (measured: 1 % of the matches fall below 0.61 on the real empty room's
    lasers, 0.64 in the simulator's clutter)."""
    min_constraint: float = Field(0.02, ge=0)
    """A match whose surfaces fix the pose in one direction only (a straight corridor: the
    smallest eigenvalue of the matched normals' mean outer product below this) is refused."""
    max_speed_mps: float = Field(3.0, gt=0)
    """A match implying a faster motion than this since the last scan is refused ..."""
    max_turn_rate_dps: float = Field(180.0, gt=0)
    """... or a faster turn (degrees per second)."""
    restart_after: int = Field(5, ge=1)
    """After this many refused scans in a row the odometry restarts from the current scan (the
    pipeline forgets its tracks: the motion in between is unknown)."""

    @model_validator(mode="after")
    def _ranges(self) -> "ScanMatchConfig":
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"scan_match.min_range_m ({self.min_range_m}) must be below "
                             f"max_range_m ({self.max_range_m})")
        g = list(self.gates_m)
        if not g or any(not (x > 0) for x in g) or g != sorted(g, reverse=True):
            raise ValueError(f"scan_match.gates_m must be positive distances, shrinking, got {g}")
        return self


class OdometryConfig(FrozenConfig):
    """Where the robot's motion comes from."""

    source: Literal["auto", "odometry", "tf", "scan_match", "stationary"] = "auto"
    """odometry: a nav_msgs/Odometry topic; tf: /tf odom -> base; scan_match: laser odometry
    from one laser's scans (`scan_match`; a log or robot without wheel odometry, such as the
    real empty room); stationary: the robot never moves (odom = base; the real labelled files);
    auto: the log's only Odometry topic, else /tf's odom -> base, else stationary (with a
    warning)."""
    scan_match: ScanMatchConfig = ScanMatchConfig()
    """The laser odometry's settings (source scan_match)."""
    topic: str | None = None
    """The Odometry topic (source odometry or auto); None: the log's only one."""
    odom_frame: str = "odom"
    """The fixed frame tracks are reported in (the parent of base in /tf)."""
    tolerance_s: float = Field(0.1, gt=0)
    """A scan may lie this far outside the odometry received so far (its pose: the nearest end)."""
    max_gap_s: float = Field(0.5, gt=0)
    """Odometry silent for longer than this (around a scan's stamp) is a gap: the scan waits
    or, if none comes, is dropped and counted (never tracked in a guessed frame)."""
    max_jump_m: float = Field(1.0, gt=0)
    """Odometry moving more than this between consecutive messages is a jump: tracks and
    detector histories are reset (a named warning)."""
    max_turn_deg: float = Field(45.0, gt=0)
    """Odometry turning more than this between consecutive messages is a jump."""


class StaticStructureConfig(FrozenConfig):
    """The static-structure test (`fusion.static_structure`): a detection whose own returns were
    there in nearly every recent scan that could see them stands on walls or furniture; it may
    update a published track near it but starts none."""

    enabled: bool = True
    window_s: float = Field(8.0, gt=0)
    """Views older than this are forgotten (s of stamp time)."""
    view_step_s: float = Field(0.25, ge=0)
    """A laser's scan is kept as a view at most this often (s)."""
    min_views: int = Field(8, ge=1)
    """A static verdict needs at least this many views that saw the detection's returns ..."""
    min_span_s: float = Field(3.0, ge=0)
    """... spanning at least this long (s): a person who just stopped is not structure yet."""
    min_share: float = Field(0.8, gt=0, le=1)
    """... and a return at the same place in at least this share of what they saw."""
    support_radius_m: float = Field(0.35, gt=0)
    """A detection's support: the current scan's returns within this of it (m)."""
    match_m: float = Field(0.1, gt=0)
    """A view's return within this (plus its beam spacing at that range) of a support return
    occupies it (m): range noise and odometry drift over `window_s`."""
    occlusion_margin_m: float = Field(0.2, ge=0)
    """A view whose beam ended more than this before a support return did not see it (m)."""
    no_return_sees_through: bool = False
    """Whether a view whose beam read no return there saw the place free. False (default): it
    says nothing (dark or shiny surfaces and dropouts give no return: it is not free space), and
    only views with a return at or beyond the place judge it. True: as a return beyond it (the
    rule before 2026-12-22; README)."""
    keep_near_track_m: float = Field(0.5, ge=0)
    """A static detection this close to a published track's predicted position still goes to
    the tracker (a person standing by a wall keeps their track; m)."""

    @model_validator(mode="after")
    def _can_be_static(self) -> "StaticStructureConfig":
        if self.min_span_s > self.window_s:
            raise ValueError(f"static_structure.min_span_s ({self.min_span_s:g} s) exceeds "
                             f"window_s ({self.window_s:g} s): nothing could ever be static")
        most = (math.floor(self.window_s / self.view_step_s + 1e-9) + 1 if self.view_step_s > 0
                else math.inf)
        if self.min_views > most:
            raise ValueError(f"static_structure.min_views ({self.min_views}) exceeds the "
                             f"{most} views window_s / view_step_s can hold: nothing could ever "
                             f"be static")
        return self


class FusionConfig(FrozenConfig):
    """The whole pipeline: lasers, odometry, detector and tracker."""

    lasers: tuple[LaserConfig, ...] = ()
    """The lasers to use; empty: every LaserScan topic of the log, mounts from its /tf_static."""
    base_frame: str | None = None
    """The robot base frame in /tf (None: base_link or base_footprint, whichever the log has)."""
    odometry: OdometryConfig = OdometryConfig()
    model: str | None = None
    """Detector checkpoint; None: the shipped default model."""
    precision: Literal["float32", "bfloat16", "auto"] = "auto"
    """The detector network's arithmetic (drow_detect InferenceConfig.precision): auto runs
    bfloat16 where the CPU has AMX tiles (~3x faster network, scores within ~1e-3 of
    float32's), float32 elsewhere."""
    tracker_config: str | None = None
    """Tracker YAML; None: the repository's config/tracker.yaml where present (else the
    built-in defaults, which equal it), as drow-track does."""
    object_radius_m: dict[str, float] = {"wheelchair": 0.6, "walker": 0.4, "person": 0.3}
    """Per class, the radius drawn for a track and published as its `size` (a planner's
    footprint of the object)."""
    footprint: tuple[tuple[float, float], ...] = ()
    """The robot's outline in the base frame ((x, y) vertices in m, a polygon of at least 3):
    every laser's returns inside it are the robot's own body, read as no return. Empty: none."""
    deskew: bool = True
    """On a moving robot, move each detection to odom with the base pose at its own beam's time
    (scan stamp + beam index * LaserScan.time_increment), not at the scan's stamp: a robot
    turning at 0.8 rad/s sweeps a 30 ms scan 1.4 degrees, 12 cm at 5 m."""
    reorder_window_s: float = Field(0.1, ge=0)
    """Scans are held at most this long (in stamp time) so that interleaved lasers reach the
    tracker in stamp order; a held scan goes on at once when every other laser has delivered a
    later one or its next scan is due after it (its last stamp plus three quarters of its
    period: steadily interleaved lasers never wait; one laser alone never waits). A scan older
    than what was already tracked is dropped and counted. The wait counts in the latency."""
    static_structure: StaticStructureConfig = StaticStructureConfig()
    """Detections on static structure start no tracks (`fusion.static_structure`)."""

    @field_validator("object_radius_m")
    @classmethod
    def _positive_radii(cls, v: dict[str, float]) -> dict[str, float]:
        bad = {k: r for k, r in v.items() if not (math.isfinite(r) and r > 0)}
        if bad:
            raise ValueError(f"object_radius_m must be positive and finite, got {bad}")
        return v

    @field_validator("footprint")
    @classmethod
    def _polygon(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        if v and (len(v) < 3 or not all(math.isfinite(c) for xy in v for c in xy)):
            raise ValueError(f"footprint must be empty or a polygon of at least 3 finite (x, y) "
                             f"vertices, got {[list(xy) for xy in v]}")
        return v

    @model_validator(mode="after")
    def _unique_topics(self) -> "FusionConfig":
        topics = [laser.topic for laser in self.lasers]
        if len(set(topics)) != len(topics):
            raise ValueError(f"lasers repeat a topic: {topics}")
        sm = self.odometry.scan_match.topic
        if self.odometry.source == "scan_match" and sm and topics and sm not in topics:
            raise ValueError(f"odometry.scan_match.topic '{sm}' is not one of the lasers "
                             f"{topics}")
        return self


def default_fusion_config_path() -> Path:
    return repo_config_dir() / "fusion.yaml"


def load_fusion_config(path: str | Path | None = None) -> FusionConfig:
    """Read a pipeline config (default: the shipped ``config/fusion.yaml`` when present)."""
    if path is None:
        path = default_fusion_config_path()
        if not path.is_file():  # an installed package without the repository's config/
            return FusionConfig()
    return load_config(FusionConfig, path)

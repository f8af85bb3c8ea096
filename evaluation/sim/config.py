"""Typed, frozen simulator configuration; defaults equal `config/sim.yaml`.

Symbols used in the docs of the modules: sigma(r) = a + b r the range noise (a = `noise_a`,
b = `noise_b`), p_drop the no-return probability of a beam, p_t the probability that a beam passes
through a transmissive surface (glass, wheel spokes).
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field, model_validator

from drow_detect.yaml_config import FrozenConfig, load_config, repo_config_dir


class MaterialConfig(FrozenConfig):
    """How a surface answers a beam: no-return probability on a hit, pass-through probability."""

    no_return_p: float = Field(0.0, ge=0, le=1)
    transmit_p: float = Field(0.0, ge=0, lt=1)


class MaterialsConfig(FrozenConfig):
    """The surface materials of the world; every primitive carries one of these names."""

    matte: MaterialConfig = MaterialConfig()
    dark: MaterialConfig = MaterialConfig(no_return_p=0.35)
    shiny: MaterialConfig = MaterialConfig(no_return_p=0.45)
    glass: MaterialConfig = MaterialConfig(no_return_p=0.5, transmit_p=0.85)
    spokes: MaterialConfig = MaterialConfig(no_return_p=0.1, transmit_p=0.6)


MATERIAL_NAMES: tuple[str, ...] = ("matte", "dark", "shiny", "glass", "spokes")
"""Material index order used by the primitive arrays (index into this tuple)."""

NO_RETURN_CODES: tuple[str, ...] = ("inf", "nan", "zero", "above_max", "below_min")
"""How a laser writes "no return": +inf, NaN, 0, a value just beyond range_max (the MiR's 29.96 / 30
at range_max 29), or a tiny value below range_min (the Leigh laser's 0.006-0.015 m)."""

DEFAULT_MOUNT_HEIGHT = 0.37
"""The laser height the agent and clutter cross-sections were first modelled at (the S300 of the
DROW data); at exactly this height every height-dependent shape is today's."""


class SensorConfig(FrozenConfig):
    """Laser geometry, mount and noise model (defaults: the SICK S300 of the DROW data)."""

    n_beams: int = Field(450, ge=2)
    angle_min_deg: float = -112.25
    angle_increment_deg: float = 0.5
    range_min: float = Field(0.01, ge=0)
    range_max: float = Field(29.95, gt=0)
    rate_hz: float = Field(13.0, gt=0)
    stamp_jitter_s: float = Field(0.002, ge=0)
    mount_height: float = Field(0.37, gt=0)
    mount_x: float = 0.25
    mount_y: float = 0.0
    mount_yaw_deg: float = 0.0
    noise_a: float = Field(0.01, ge=0)
    noise_b: float = Field(0.004, ge=0)
    dropout_p: float = Field(0.002, ge=0, le=1)
    grazing_cos: float = Field(0.12, ge=0, le=1)
    grazing_p: float = Field(0.6, ge=0, le=1)
    mixed_pixel_p: float = Field(0.35, ge=0, le=1)
    mixed_edge_m: float = Field(0.3, gt=0)
    materials: MaterialsConfig = MaterialsConfig()
    veil_p: float = Field(0.0, ge=0, le=1)
    veil_beams: int = Field(3, ge=1)
    edge_mask_deg: float = Field(0.0, ge=0)
    no_return_codes: dict[str, float] = {"inf": 1.0}
    no_return_above_m: float = Field(0.01, gt=0)

    @model_validator(mode="after")
    def _fov(self) -> "SensorConfig":
        bad = sorted(set(self.no_return_codes) - set(NO_RETURN_CODES))
        if bad:
            raise ValueError(f"no_return_codes: unknown code(s) {bad} (known: {', '.join(NO_RETURN_CODES)})")
        if any(v < 0 for v in self.no_return_codes.values()) or sum(self.no_return_codes.values()) <= 0:
            raise ValueError("no_return_codes: shares must be >= 0 with a positive sum")
        if self.angle_increment_deg == 0.0:
            raise ValueError("angle_increment_deg must be non-zero")
        if abs(self.angle_increment_deg) * (self.n_beams - 1) > 360.0 + 1e-6:
            raise ValueError("n_beams * angle_increment_deg covers more than 360 deg")
        if self.range_max <= self.range_min:
            raise ValueError("range_max must exceed range_min")
        return self

    @property
    def angle_min(self) -> float:
        return math.radians(self.angle_min_deg)

    @property
    def angle_increment(self) -> float:
        return math.radians(self.angle_increment_deg)


MAIN_LASER_TOPIC = "/scan"
"""The LaserScan topic of the main laser (`sensor`)."""
MAIN_LASER_FRAME = "laser"
"""The frame of the main laser's scans, ground truth and annotations (`base_link` -> it on
/tf_static)."""
RESERVED_TOPICS: tuple[str, ...] = (MAIN_LASER_TOPIC, "/odom", "/tf", "/tf_static")
"""Topics of an MCAP log that an extra laser may not take (nor anything under /ground_truth/)."""
RESERVED_FRAMES: tuple[str, ...] = (MAIN_LASER_FRAME, "base_link", "odom")
"""Frames of an MCAP log that an extra laser may not take."""
LASER_GEOMETRY_KEYS: tuple[str, ...] = ("n_beams", "angle_min_deg", "angle_increment_deg",
                                        "range_max", "rate_hz")
"""The `sensor` keys an extra laser may set for itself (None there: the recording's `sensor`)."""


class ExtraLaserConfig(FrozenConfig):
    """One more laser on the robot (MCAP only), ray-cast in the same world at its own rate.

    It is the recording's `sensor` (noise, materials, no-return codes, height) with its own mount
    and whichever beam-geometry keys it sets; its first scan is `offset_s` after the main laser's,
    so that lasers interleave. Ground truth stays the main laser's (`/ground_truth/*`, `laser`)."""

    topic: str = Field(min_length=1)  # its LaserScan topic
    frame_id: str = Field(min_length=1)  # header.frame_id of its scans; base_link -> it on /tf_static
    mount_x: float = Field(allow_inf_nan=False)  # position in base_link (forward, m)
    mount_y: float = Field(allow_inf_nan=False)  # position in base_link (left, m)
    mount_yaw_deg: float = Field(allow_inf_nan=False)  # yaw in base_link (deg, CCW)
    n_beams: int | None = Field(None, ge=2)
    angle_min_deg: float | None = None
    angle_increment_deg: float | None = None  # may be negative (the MiR's scanners)
    range_max: float | None = Field(None, gt=0)
    rate_hz: float | None = Field(None, gt=0)
    offset_s: float = Field(0.0, ge=0, allow_inf_nan=False)  # first scan after the main laser's first

    @model_validator(mode="after")
    def _names(self) -> "ExtraLaserConfig":
        if self.topic in RESERVED_TOPICS or self.topic.startswith("/ground_truth"):
            raise ValueError(f"topic: '{self.topic}' is taken by the log (the main laser is "
                             f"{MAIN_LASER_TOPIC}; also {', '.join(RESERVED_TOPICS[1:])}, "
                             f"/ground_truth/*)")
        if self.frame_id in RESERVED_FRAMES:
            raise ValueError(f"frame_id: '{self.frame_id}' is taken (the main laser is "
                             f"'{MAIN_LASER_FRAME}'; also base_link, odom)")
        return self

    def sensor(self, base: SensorConfig) -> SensorConfig:
        """`base` (a recording's sensor) with this laser's mount and geometry keys; ValueError
        (pydantic's) if the combination is not a valid laser."""
        upd = {k: getattr(self, k) for k in LASER_GEOMETRY_KEYS if getattr(self, k) is not None}
        upd.update(mount_x=self.mount_x, mount_y=self.mount_y, mount_yaw_deg=self.mount_yaw_deg)
        return SensorConfig.model_validate({**base.model_dump(), **upd})


class OdometryConfig(FrozenConfig):
    """Wheel-odometry error: per-recording systematic errors plus motion-proportional noise."""

    scale_sigma_v: float = Field(0.01, ge=0)
    scale_sigma_w: float = Field(0.02, ge=0)
    curvature_bias_sigma: float = Field(0.01, ge=0)
    noise_ds_per_sqrt_m: float = Field(0.02, ge=0)
    noise_dth_per_sqrt_rad: float = Field(0.03, ge=0)
    noise_dth_per_sqrt_m: float = Field(0.005, ge=0)


class RobotConfig(FrozenConfig):
    """The robot's driving behaviour (differential drive) and its odometry."""

    radius: float = Field(0.35, gt=0)
    max_speed: float = Field(0.6, gt=0)
    max_turn_rate: float = Field(0.8, gt=0)
    accel: float = Field(0.5, gt=0)
    turn_accel: float = Field(1.5, gt=0)
    stop_prob: float = Field(0.5, ge=0, le=1)
    stop_s: tuple[float, float] = (1.0, 10.0)
    yield_distance: float = Field(0.9, gt=0)
    odometry: OdometryConfig = OdometryConfig()


class ClassConfig(FrozenConfig):
    """Population and motion of one agent class."""

    count: tuple[int, int]
    speed: tuple[float, float]
    turn_rate: float = Field(gt=0)
    radius: float = Field(gt=0)
    static_fraction: float = Field(ge=0, le=1)
    stop_prob: float = Field(ge=0, le=1)
    stop_s: tuple[float, float]


class AgentsConfig(FrozenConfig):
    """The wheelchairs, walkers and persons of an area and how they move."""

    wheelchair: ClassConfig = ClassConfig(count=(3, 6), speed=(0.4, 0.9), turn_rate=1.2,
                                          radius=0.38, static_fraction=0.3, stop_prob=0.5,
                                          stop_s=(2.0, 20.0))
    walker: ClassConfig = ClassConfig(count=(3, 5), speed=(0.3, 0.7), turn_rate=1.0,
                                      radius=0.35, static_fraction=0.15, stop_prob=0.5,
                                      stop_s=(2.0, 15.0))
    person: ClassConfig = ClassConfig(count=(3, 7), speed=(0.6, 1.4), turn_rate=3.0,
                                      radius=0.22, static_fraction=0.2, stop_prob=0.5,
                                      stop_s=(1.0, 15.0))
    near_robot_goal_p: float = Field(0.6, ge=0, le=1)
    near_robot_m: float = Field(7.0, gt=0)
    repulsion_m: float = Field(1.0, gt=0)
    replan_blocked_s: float = Field(2.0, gt=0)


class WorldConfig(FrozenConfig):
    """Procedural care-facility areas: kinds, sizes, clutter and surface materials."""

    kind_weights: tuple[float, float, float] = (1.0, 1.0, 2.0)
    corridor_length: tuple[float, float] = (16.0, 36.0)
    corridor_width: tuple[float, float] = (1.8, 2.8)
    room_width: tuple[float, float] = (3.2, 4.6)
    room_depth: tuple[float, float] = (3.6, 5.0)
    hall_width: tuple[float, float] = (9.0, 18.0)
    hall_depth: tuple[float, float] = (8.0, 14.0)
    door_width: tuple[float, float] = (1.0, 1.3)
    no_room_p: float = Field(0.2, ge=0, le=1)
    door_leaf_p: float = Field(0.6, ge=0, le=1)
    glass_wall_p: float = Field(0.3, ge=0, le=1)
    dark_p: float = Field(0.25, ge=0, le=1)
    shiny_p: float = Field(0.35, ge=0, le=1)
    clutter: float = Field(1.0, ge=0)
    grid_m: float = Field(0.1, gt=0)
    plan_grid_m: float = Field(0.25, gt=0)
    plan_clearance: float = Field(0.4, gt=0)


class ProtocolConfig(FrozenConfig):
    """The DROW annotation protocol (which scans of a recording carry annotations)."""

    batch_size: int = Field(100, ge=1)
    scan_every: int = Field(5, ge=1)
    batch_every: int = Field(4, ge=1)
    annotate_all: bool = False


class GroundTruthConfig(FrozenConfig):
    """Which objects a scan's ground truth lists (and annotators would label)."""

    min_returns: int = Field(5, ge=0)
    max_range: float = Field(29.95, gt=0)


class RecordingConfig(FrozenConfig):
    """How `--scans N` is cut into recordings, and the simulated clock."""

    scans_per_recording: int = Field(1000, ge=1)
    epoch_s: tuple[float, float] = (1.4e9, 1.5e9)
    seq_start: tuple[int, int] = (0, 100000)


Range = tuple[float, float]


def _check_ranges(model: FrozenConfig) -> None:
    for name, value in model:
        if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, float) for v in value):
            if value[0] > value[1]:
                raise ValueError(f"{name}: [lo, hi] needs lo <= hi, got {list(value)}")


class SensorVarietyConfig(FrozenConfig):
    """Per-recording sensor variety: each range set here is drawn uniformly per recording (from the
    recording's own `variety` stream) and replaces the `sensor` value; unset keys keep `sensor`.
    Nothing set (the default): every recording uses `sensor` as it is."""

    increment_deg: Range | None = None  # |angle increment|; with fov_deg it gives n_beams
    fov_deg: Range | None = None  # field of view, centred straight ahead (360: a full circle)
    negative_increment_p: float = Field(0.0, ge=0, le=1)  # share of lasers with a negative increment
    range_max: Range | None = None
    noise_a: Range | None = None
    noise_b: Range | None = None
    dropout_p: Range | None = None
    mixed_pixel_p: Range | None = None
    veil_p: Range | None = None
    mount_height: Range | None = None
    edge_mask_deg: Range | None = None  # masked beams at both ends of the field of view
    edge_mask_p: float = Field(0.0, ge=0, le=1)  # share of lasers with such a mask
    no_return_codes: dict[str, float] | None = None  # weights of the recording's main no-return code
    no_return_secondary_share: Range = (0.0, 0.0)  # share of no-returns written with a second code
    no_return_above_m: Range | None = None

    @model_validator(mode="after")
    def _ok(self) -> "SensorVarietyConfig":
        _check_ranges(self)
        if self.increment_deg is not None and self.increment_deg[0] <= 0:
            raise ValueError("increment_deg must be > 0 (the sign comes from negative_increment_p)")
        if self.fov_deg is not None and not (0 < self.fov_deg[0] and self.fov_deg[1] <= 360.0):
            raise ValueError("fov_deg must lie in (0, 360]")
        if self.no_return_codes is not None:
            bad = sorted(set(self.no_return_codes) - set(NO_RETURN_CODES))
            if bad:
                raise ValueError(f"no_return_codes: unknown code(s) {bad} (known: {', '.join(NO_RETURN_CODES)})")
            if any(v < 0 for v in self.no_return_codes.values()) or sum(self.no_return_codes.values()) <= 0:
                raise ValueError("no_return_codes: weights must be >= 0 with a positive sum")
        return self

    @property
    def enabled(self) -> bool:
        return self != SensorVarietyConfig()

    @property
    def changes_geometry(self) -> str | None:
        """The first key that draws a beam layout other than `sensor`'s (None: none does)."""
        for key in ("increment_deg", "fov_deg"):
            if getattr(self, key) is not None:
                return key
        return "negative_increment_p" if self.negative_increment_p > 0 else None


class ObjectVarietyConfig(FrozenConfig):
    """Object variants, drawn from the recording's own `bodies` stream after today's body is built
    (so the agents' motion never changes). All probabilities 0 (the default): today's objects."""

    walker_three_wheel_p: float = Field(0.0, ge=0, le=1)  # tri-wheel rollator: one front wheel
    walker_basket_p: float = Field(0.0, ge=0, le=1)  # basket/bag under the seat (seen at 0.38-0.5 m)
    wheelchair_scale_p: float = Field(0.0, ge=0, le=1)  # paediatric / bariatric / long reclining chairs
    wheelchair_width_scale: Range = (0.8, 1.25)
    wheelchair_length_scale: Range = (0.9, 1.3)
    wheelchair_transit_p: float = Field(0.0, ge=0, le=1)  # small rear wheels (attendant-propelled)
    wheelchair_attendant_p: float = Field(0.0, ge=0, le=1)  # pushed by a caregiver (legs at the handles)
    wheelchair_leg_rest_p: float = Field(0.0, ge=0, le=1)  # elevated leg rests: the legs stretched forward
    person_legs_together_p: float = Field(0.0, ge=0, le=1)  # legs touching: one merged cluster
    person_long_coat_p: float = Field(0.0, ge=0, le=1)  # extra share in a long skirt/coat (one blob)

    @model_validator(mode="after")
    def _ok(self) -> "ObjectVarietyConfig":
        _check_ranges(self)
        return self


class ClutterVarietyConfig(FrozenConfig):
    """Extra hard negatives, drawn from the recording's own `extras` stream after the furniture
    (all off by default: today's areas)."""

    door_frame_p: float = Field(0.0, ge=0, le=1)  # a doorway has jambs standing proud of the wall
    poles_per_100m2: float = Field(0.0, ge=0)  # drip stands, coat stands, standard lamps (thin poles)

    @model_validator(mode="after")
    def _ok(self) -> "ClutterVarietyConfig":
        _check_ranges(self)
        return self


class VarietyConfig(FrozenConfig):
    """Per-recording variety of sensors, objects and clutter (off by default: `config/sim.yaml`
    writes today's recordings; `config/sim_varied.yaml` switches it on)."""

    sensor: SensorVarietyConfig = SensorVarietyConfig()
    objects: ObjectVarietyConfig = ObjectVarietyConfig()
    clutter: ClutterVarietyConfig = ClutterVarietyConfig()


class SimConfig(FrozenConfig):
    """The whole simulator configuration (`config/sim.yaml`)."""

    sensor: SensorConfig = SensorConfig()
    robot: RobotConfig = RobotConfig()
    agents: AgentsConfig = AgentsConfig()
    world: WorldConfig = WorldConfig()
    protocol: ProtocolConfig = ProtocolConfig()
    ground_truth: GroundTruthConfig = GroundTruthConfig()
    recording: RecordingConfig = RecordingConfig()
    variety: VarietyConfig = VarietyConfig()
    lasers: tuple[ExtraLaserConfig, ...] = ()

    @model_validator(mode="after")
    def _lasers(self) -> "SimConfig":
        for key in ("topic", "frame_id"):
            seen: dict[str, int] = {}
            for i, laser in enumerate(self.lasers):
                name = getattr(laser, key)
                if name in seen:
                    raise ValueError(f"lasers.{i}.{key}: '{name}' repeats lasers.{seen[name]}.{key}")
                seen[name] = i
        for i, laser in enumerate(self.lasers):
            try:
                laser.sensor(self.sensor)
            except ValueError as exc:
                msg = exc.errors()[0]["msg"] if hasattr(exc, "errors") else str(exc)
                msg = msg.removeprefix("Value error, ")
                raise ValueError(f"lasers.{i}: with the `sensor` values it does not set, not a "
                                 f"valid laser: {msg}") from None
        return self


def default_config_path() -> Path:
    """The shipped `config/sim.yaml` of the source checkout."""
    return repo_config_dir() / "sim.yaml"


def load_sim_config(path: str | Path | None = None) -> SimConfig:
    """Load `path` (default: the shipped `config/sim.yaml`, or the built-in defaults without it)."""
    if path is None:
        path = default_config_path()
        if not path.exists():
            return SimConfig()
    return load_config(SimConfig, path)


def with_protocol(cfg: SimConfig, annotate_all: bool = False, batch_every: int | None = None) -> SimConfig:
    """`cfg` with the annotation protocol overridden (`drow-sim --annotate-all / --batch-every`)."""
    update: dict = {"annotate_all": True} if annotate_all else {}
    if batch_every is not None:
        update["batch_every"] = batch_every
    if not update:
        return cfg
    protocol = ProtocolConfig.model_validate({**cfg.protocol.model_dump(), **update})  # checks ranges
    return cfg.model_copy(update={"protocol": protocol})

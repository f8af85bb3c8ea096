"""Extra lasers of a recording (`SimConfig.lasers`): their sensors, random streams and schedule.

Laser j scans at the true times `offset_s + m / rate_hz` (m = 0, 1, ...) after the main laser's
first scan, from its own mount on the robot's true pose, in the same world as the main laser.
Each extra laser draws from its own three generators (sensor: see-through, mixed pixels, noise,
no-returns; artefacts: veiling and no-return codes; clock: stamp jitter), spawned from the
recording's seed material after the recording's own streams, so adding a laser never changes
the draws of another laser's measurement model. Its scans carry no ground truth: by the
project's MCAP convention ground truth is per main-laser scan, in the main laser's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drow_detect.scan import Scan
from evaluation.sim.config import ExtraLaserConfig, SensorConfig
from evaluation.sim.raycast import BeamGeometry

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class ExtraScan:
    """One scan of an extra laser, with the robot's state at it (no ground truth: see module)."""

    laser: int  # index into `SimConfig.lasers`
    topic: str
    scan: Scan  # frame_id: the laser's; seq: index on its topic
    base_pose: Pose  # true base_link pose in the area frame
    laser_pose: Pose  # true pose of this laser in the area frame
    odom: Pose  # wheel-odometry pose of base_link (odom frame)
    odom_twist: tuple[float, float]  # odometry forward speed (m/s) and turn rate (rad/s)


@dataclass(frozen=True)
class LaserStreams:
    """The random generators of one extra laser (see the module docstring)."""

    sensor: np.random.Generator
    artefacts: np.random.Generator
    clock: np.random.Generator

    @classmethod
    def spawn(cls, seed: np.random.SeedSequence) -> "LaserStreams":
        sensor, artefacts, clock = (np.random.default_rng(s) for s in seed.spawn(3))
        return cls(sensor, artefacts, clock)


def mounted(pose: Pose, sensor: SensorConfig) -> Pose:
    """The pose of a laser mounted as `sensor` says on a base at `pose` (same frame as `pose`)."""
    x, y, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    return (x + c * sensor.mount_x - s * sensor.mount_y, y + s * sensor.mount_x + c * sensor.mount_y,
            phi + math.radians(sensor.mount_yaw_deg))


class ExtraLaser:
    """One extra laser of a recording: its sensor (the recording's with its overrides), beam
    layout, streams, and the index and true time of its next scan."""

    def __init__(self, index: int, cfg: ExtraLaserConfig, base: SensorConfig,
                 seed: np.random.SeedSequence) -> None:
        self.index, self.cfg = index, cfg
        try:
            self.sensor = s = cfg.sensor(base)
        except ValueError as exc:  # a recording's drawn sensor (variety) with the overrides
            raise ValueError(f"lasers.{index} ({cfg.topic}): not a valid laser with this "
                             f"recording's sensor: {exc}") from None
        self.geom = BeamGeometry(s.n_beams, s.angle_min, s.angle_increment, s.range_max)
        self.streams = LaserStreams.spawn(seed)
        self.period = 1.0 / s.rate_hz
        self.next = 0  # index of its next scan

    @property
    def next_time(self) -> float:
        """True time of the next scan, seconds after the main laser's first scan."""
        return self.cfg.offset_s + self.next * self.period

    def make_scan(self, ranges: np.ndarray, t0: float) -> Scan:
        """The next scan from measured ranges (inf = no return); draws its stamp jitter."""
        s = self.sensor
        stamp = t0 + self.next_time + s.stamp_jitter_s * float(self.streams.clock.standard_normal())
        scan = Scan(ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max, stamp,
                    self.cfg.frame_id, self.next)
        self.next += 1
        return scan

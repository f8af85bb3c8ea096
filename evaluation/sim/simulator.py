"""The frame generator: one recording = one area, a driving robot, agents, scans and ground truth.

Ground truth per scan (`GtFrame`): every agent whose centre is inside the field of view, at most
`ground_truth.max_range` away, and visible, i.e. at least `ground_truth.min_returns` beams of the
recorded scan return from its surface (not counting mixed pixels; what an annotator could label). Positions are in the laser frame
at that scan (true pose); velocities are the object's world (odom-frame) velocity expressed in
the laser frame's axes, not relative to the moving robot. The same criterion gives the DROW
annotations of the annotated scans, so annotations are the ground truth of those scans.
Each object carries its returns; the agents in view and in range with fewer returns (occluded,
too sparse to label) are the frame's `unlabelled` objects: "don't care" for scoring.
`SimFrame.truth` lists every agent in the same frame, unfiltered (no field of view, range or
visibility test): the agents' true states, which do not depend on the sensor model.

Random streams (`RecordingStreams`): each concern draws from its own generator, all spawned from
the recording's seed material (`recording_seed(split, seed, k)`): the area and clutter, the robot's
motion, its odometry errors, the agents (classes, bodies, spawn, goals, motion, gait), the clock
(epoch, first seq, stamp jitter) and the sensor (see-through draws, mixed pixels, range noise,
dropouts, material and grazing no-returns). Seed and split therefore fix the scenario - the area,
the agents' trajectories and the robot's true path - whatever the sensor's geometry (beam count,
angles, mirroring) or noise settings, so sensor ablations are paired and see the same world. The
scan rate is the exception: it is the simulation's time step, so it is part of the scenario.

Variety (`SimConfig.variety`, off in `config/sim.yaml`, on in `config/sim_varied.yaml`) draws from
four more streams, appended after the six above so that those stay what they always were:
`variety` (the recording's sensor: beam layout, range, noise, height, no-return codes; see
`variety.py`), `bodies` (object variants and the height-dependent parts of the bodies), `extras`
(hard-negative clutter: door frames, poles) and `artefacts` (per scan: veiling and the no-return
codes). The laser height is a sensor setting that does change the world as seen: the agents' and
the clutter's cross-sections are taken at it (at the default 0.37 m they are exactly today's).

Extra lasers (`SimConfig.lasers`, none by default; see `lasers.py`) scan the same world from their
own mounts at their own rates. The world then steps from scan to scan of any laser instead of by
the main laser's period, so, like the scan rate, the extra lasers are part of the scenario (the
robot's and the agents' paths are not those of the same seed with the main laser alone). Each
`SimFrame` carries the extra lasers' scans taken since the previous main scan (`extra_scans`,
earlier than its own scan); `--scans N` counts the main laser's scans. With no extra lasers the
world steps exactly one main period per scan, as it always did.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields, replace

import numpy as np

from drow_detect.data.ground_truth import Annotations, GtFrame, GtObject
from drow_detect.scan import Scan
from evaluation.sim.agents import Population
from evaluation.sim.config import MAIN_LASER_FRAME, SimConfig
from evaluation.sim.lasers import ExtraLaser, ExtraScan, mounted
from evaluation.sim.protocol import is_annotated
from evaluation.sim.raycast import BeamGeometry, cast
from evaluation.sim.robot import Robot
from evaluation.sim.sensor import encode_no_return, material_tables, measure, noise_sigma
from evaluation.sim.variety import draw_sensor
from evaluation.sim.world import World, generate_world, recording_seed


@dataclass(frozen=True)
class SimFrame:
    """One simulated scan with everything known about it."""

    index: int  # scan index within the recording (the annotation protocol counts this)
    scan: Scan  # ranges; no return is inf (or as `sensor.no_return_codes` writes it)
    base_pose: tuple[float, float, float]  # true base_link pose in the area frame
    laser_pose: tuple[float, float, float]  # true laser pose in the area frame
    odom: tuple[float, float, float]  # noisy wheel-odometry pose of base_link (odom frame)
    odom_twist: tuple[float, float]  # odometry forward speed (m/s) and turn rate (rad/s)
    gt: GtFrame
    annotated: bool
    annotations: Annotations | None
    returns: dict[int, int]  # object id -> returns on it (objects with at least one)
    truth: GtFrame  # every agent (no view/range/visibility filter), same frames as `gt`
    extra_scans: tuple[ExtraScan, ...] = ()  # extra lasers' scans since the previous main scan


def recording_stem(split: str, seed: int, k: int) -> str:
    return f"sim-{split}-{seed}-{k}"


@dataclass(frozen=True)
class RecordingStreams:
    """One generator per concern of a recording (see the module docstring). The fields are the
    spawn order: append only (reordering would change every recording; "area" is child 0 as it
    always was, so the areas stay the same)."""

    area: np.random.Generator
    robot: np.random.Generator
    odometry: np.random.Generator
    agents: np.random.Generator
    clock: np.random.Generator
    sensor: np.random.Generator
    variety: np.random.Generator
    bodies: np.random.Generator
    extras: np.random.Generator
    artefacts: np.random.Generator

    @classmethod
    def spawn(cls, split: str, seed: int, k: int) -> "RecordingStreams":
        children = recording_seed(split, seed, k).spawn(len(STREAM_NAMES))
        return cls(**{name: np.random.default_rng(ss) for name, ss in zip(STREAM_NAMES, children)})

    @staticmethod
    def laser_seeds(split: str, seed: int, k: int, n: int) -> list[np.random.SeedSequence]:
        """Seed material of the recording's n extra lasers: the children spawned after the
        recording's own streams (which therefore stay what they are)."""
        children = recording_seed(split, seed, k).spawn(len(STREAM_NAMES) + n)
        return children[len(STREAM_NAMES):]


STREAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(RecordingStreams))
"""The independent random streams of a recording, in spawn order."""


class Recording:
    """Recording k of (split, seed): its area, robot and agents, and the scans they make."""

    def __init__(self, cfg: SimConfig, split: str, seed: int, k: int = 0,
                 kind: str | None = None) -> None:
        self.cfg = cfg
        self.split, self.seed, self.k = split, seed, k
        self.stem = recording_stem(split, seed, k)
        self.streams = st = RecordingStreams.spawn(split, seed, k)
        self.sensor = s = draw_sensor(cfg.sensor, cfg.variety.sensor, st.variety)
        self.world: World = generate_world(st.area, cfg.world, kind, height=s.mount_height,
                                           clutter=cfg.variety.clutter, extras_rng=st.extras)
        self.robot = Robot(st.robot, self.world, cfg.robot, st.odometry)
        self.agents = Population(st.agents, self.world, cfg.agents, self.robot.xy, cfg.robot.radius,
                                 height=s.mount_height, variety=cfg.variety.objects,
                                 bodies_rng=st.bodies)
        self.geom = BeamGeometry(s.n_beams, s.angle_min, s.angle_increment, s.range_max)
        no_ret, transmit = material_tables(s)
        w, a = self.world, self.agents
        self._n_static_c = len(w.circles)
        self._n_static_s = len(w.segments)
        self.prim_mat = np.concatenate([w.circle_mat, a.c_mat, w.segment_mat, a.s_mat])
        self.prim_owner = np.concatenate([np.full(len(w.circles), -1, np.intp), a.c_owner,
                                          np.full(len(w.segments), -1, np.intp), a.s_owner])
        self.no_return_p = no_ret
        self.transmit = transmit[self.prim_mat]
        self.t0 = float(st.clock.uniform(*cfg.recording.epoch_s))
        lo, hi = cfg.recording.seq_start
        self.seq0 = int(st.clock.integers(lo, hi + 1))
        self.dt = 1.0 / s.rate_hz
        self._index = 0
        seeds = RecordingStreams.laser_seeds(split, seed, k, len(cfg.lasers))
        self.lasers = [ExtraLaser(j, lc, s, ss) for j, (lc, ss) in enumerate(zip(cfg.lasers, seeds))]
        self._now = 0.0  # true time of the world's state, seconds after the first main scan

    def laser_pose(self) -> tuple[float, float, float]:
        """The main laser's true pose in the area frame."""
        return mounted(self.robot.pose, self.sensor)

    def _advance(self, t: float) -> None:
        """Step the robot and the agents to true time t (one main period without extra lasers)."""
        dt = self.dt if not self.lasers else t - self._now
        if dt > 0.0:
            self.robot.step(self.streams.robot, dt, self.agents.pos, self.agents.radius)
            self.agents.step(self.streams.agents, dt, self.robot.xy, self.cfg.robot.radius)
        self._now = t

    def _extra_scans_before(self, t: float) -> list[ExtraScan]:
        """Every extra laser's scans due before true time t, in time order (ties: list order)."""
        out = []
        while self.lasers:
            laser = min(self.lasers, key=lambda las: (las.next_time, las.index))
            if laser.next_time >= t:
                break
            self._advance(laser.next_time)
            out.append(self._extra_scan(laser))
        return out

    def _extra_scan(self, laser: ExtraLaser) -> ExtraScan:
        robot, st = self.robot, laser.streams
        pose = mounted(robot.pose, laser.sensor)
        ac, asg = self.agents.primitives()
        circles = np.concatenate([self.world.circles, ac])
        segments = np.concatenate([self.world.segments, asg])
        hits = cast(laser.geom, *pose, circles, segments, self.transmit, st.sensor)
        ranges = measure(hits, self.prim_mat, self.no_return_p, laser.sensor, st.sensor,
                         st.artefacts)
        scan = laser.make_scan(encode_no_return(ranges, laser.sensor, st.artefacts), self.t0)
        return ExtraScan(laser.index, laser.cfg.topic, scan, robot.pose, pose,
                         (float(robot.odom[0]), float(robot.odom[1]), float(robot.odom[2])),
                         (robot.odom_v, robot.odom_w))

    def frames(self, n: int) -> Iterator[SimFrame]:
        """Simulate n main-laser scans, each with the extra lasers' scans due before it (the
        generator continues the recording's state)."""
        cfg, st, robot, agents = self.cfg, self.streams, self.robot, self.agents
        s, gtc = self.sensor, cfg.ground_truth
        geom = self.geom
        half_fov = 0.5 * abs(s.angle_increment) * (s.n_beams - 1) + 0.5 * abs(s.angle_increment)
        fov_centre = s.angle_min + 0.5 * (s.n_beams - 1) * s.angle_increment
        for i in range(n):
            extra = tuple(self._extra_scans_before(self._index * self.dt))
            if self._index > 0:  # the first scan sees the initial state
                self._advance(self._index * self.dt)
            lx, ly, lyaw = self.laser_pose()
            ac, asg = agents.primitives()
            circles = np.concatenate([self.world.circles, ac])
            segments = np.concatenate([self.world.segments, asg])
            hits = cast(geom, lx, ly, lyaw, circles, segments, self.transmit, st.sensor)
            ranges = measure(hits, self.prim_mat, self.no_return_p, s, st.sensor, st.artefacts)
            idx = self._index
            self._index += 1
            stamp = self.t0 + idx * self.dt + s.stamp_jitter_s * float(st.clock.standard_normal())
            seq = self.seq0 + idx
            scan = Scan(encode_no_return(ranges, s, st.artefacts), s.angle_min, s.angle_increment,
                        s.range_min, s.range_max, stamp, MAIN_LASER_FRAME, seq)
            # ground truth in the laser frame
            owner = np.where(hits.prim >= 0, self.prim_owner[np.maximum(hits.prim, 0)], -1)
            with np.errstate(invalid="ignore"):  # a return from the surface hit, not a mixed pixel
                on_surface = np.abs(ranges - hits.dist) <= 4.0 * noise_sigma(hits.dist, s) + 0.02
            seen = owner[(owner >= 0) & on_surface]
            counts = np.bincount(seen, minlength=agents.n)
            d = agents.pos - np.array([lx, ly])
            c, si = math.cos(lyaw), math.sin(lyaw)
            gx = c * d[:, 0] + si * d[:, 1]
            gy = -si * d[:, 0] + c * d[:, 1]
            vx = c * agents.vel[:, 0] + si * agents.vel[:, 1]
            vy = -si * agents.vel[:, 0] + c * agents.vel[:, 1]
            rel = (np.arctan2(gy, gx) - fov_centre + math.pi) % (2 * math.pi) - math.pi
            in_view = (np.abs(rel) <= half_fov) & (np.hypot(gx, gy) <= gtc.max_range)
            listed = in_view & (counts >= gtc.min_returns)
            everyone = tuple(GtObject(int(agents.ids[j]), str(agents.cls[j]), float(gx[j]),
                                      float(gy[j]), float(vx[j]), float(vy[j]))
                             for j in range(agents.n))

            def seen_by_this_laser(keep: np.ndarray) -> tuple[GtObject, ...]:
                return tuple(replace(everyone[j], returns=int(counts[j]))
                             for j in np.flatnonzero(keep))

            gt = GtFrame(seq, stamp, seen_by_this_laser(listed),
                         seen_by_this_laser(in_view & ~listed))
            objects = gt.objects
            annotated = is_annotated(idx, cfg.protocol)
            ann = Annotations.from_objects(seq, objects) if annotated else None
            returns = {int(agents.ids[j]): int(counts[j]) for j in np.flatnonzero(counts)}
            yield SimFrame(idx, scan, robot.pose, (lx, ly, lyaw),
                           (float(robot.odom[0]), float(robot.odom[1]), float(robot.odom[2])),
                           (robot.odom_v, robot.odom_w), gt, annotated, ann, returns,
                           GtFrame(seq, stamp, everyone), extra)


def recordings(cfg: SimConfig, split: str, seed: int, n_scans: int) -> Iterator[tuple[Recording, int]]:
    """The recordings that make up `n_scans` scans of (split, seed), with their scan counts."""
    per = cfg.recording.scans_per_recording
    k = 0
    left = n_scans
    while left > 0:
        m = min(per, left)
        yield Recording(cfg, split, seed, k), m
        left -= m
        k += 1

"""The robot: differential-drive motion between goals, and its noisy, drifting wheel odometry.

The true pose moves the laser (scans are cast from it and ground truth is expressed in it); the
odometry pose is what the robot believes: the true wheel motion with per-recording scale errors,
a curvature bias (wheel-size asymmetry, rad per metre) and random-walk noise growing with the
square root of the distance travelled and the angle turned.

Randomness: the motion (start, goals, stops) draws from the generator passed to the constructor
and to `step`; the odometry errors (per-recording scale and bias, per-step random walk) draw only
from `odom_rng`, so the odometry noise settings never change where the robot drives.
"""

from __future__ import annotations

import math

import numpy as np

from evaluation.sim.config import RobotConfig
from evaluation.sim.world import World


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class Robot:
    """True pose (x, y, phi), velocities (v, w) and the odometry estimate of a driving robot."""

    def __init__(self, rng: np.random.Generator, world: World, cfg: RobotConfig,
                 odom_rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.odom_rng = odom_rng
        self.world = world
        planner = world.planner
        nodes = np.flatnonzero(world.grid.clearance_at(planner.node_xy) >= cfg.radius + 0.15)
        start = planner.node_xy[int(rng.choice(nodes if nodes.size else np.arange(planner.n_nodes)))]
        self.x, self.y = float(start[0]), float(start[1])
        self.phi = float(rng.uniform(-math.pi, math.pi))
        self.v = 0.0
        self.w = 0.0
        self.goal = self._new_goal(rng)
        self.stop_left = 0.0
        self.blocked_s = 0.0
        oc = cfg.odometry
        self.scale_v = 1.0 + float(odom_rng.normal(0.0, oc.scale_sigma_v))
        self.scale_w = 1.0 + float(odom_rng.normal(0.0, oc.scale_sigma_w))
        self.curv_bias = float(odom_rng.normal(0.0, oc.curvature_bias_sigma))
        self.odom = np.zeros(3)  # odometry starts at its own origin
        self.odom_v = 0.0
        self.odom_w = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.phi

    def _new_goal(self, rng: np.random.Generator) -> int:
        goals = self.world.goals
        d = np.hypot(*(self.world.planner.node_xy[goals] - self.xy).T)
        far = goals[d > 3.0]
        return int(rng.choice(far if far.size else goals))

    def step(self, rng: np.random.Generator, dt: float, others_xy: np.ndarray,
             others_r: np.ndarray) -> None:
        """Drive for dt towards the goal (turning in place when facing away), yielding to people.

        `rng` drives the motion only; the odometry update draws from `self.odom_rng`."""
        cfg = self.cfg
        v_cmd, w_cmd = 0.0, 0.0
        if self.stop_left > 0.0:
            self.stop_left -= dt
        else:
            gxy = self.world.planner.node_xy[self.goal]
            to_goal = math.hypot(gxy[0] - self.x, gxy[1] - self.y)
            if to_goal < 0.4:
                if rng.random() < cfg.stop_prob:
                    self.stop_left = float(rng.uniform(*cfg.stop_s))
                self.goal = self._new_goal(rng)
            else:
                tgt = self.world.planner.step_target(self.xy, self.goal)
                err = _wrap(math.atan2(tgt[1] - self.y, tgt[0] - self.x) - self.phi)
                w_cmd = float(np.clip(1.5 * err, -cfg.max_turn_rate, cfg.max_turn_rate))
                if abs(err) < 1.0:
                    v_cmd = cfg.max_speed * math.cos(err) ** 2 * min(1.0, 0.3 + to_goal / 1.5)
                if others_xy.size:  # yield to anyone close in front
                    d = others_xy - self.xy
                    dist = np.hypot(d[:, 0], d[:, 1]) - others_r - cfg.radius
                    bearing = np.arctan2(d[:, 1], d[:, 0]) - self.phi
                    ahead = np.cos(bearing) > math.cos(math.radians(50))
                    if (ahead & (dist < cfg.yield_distance)).any():
                        v_cmd = 0.0
        self.v += float(np.clip(v_cmd - self.v, -cfg.accel * dt, cfg.accel * dt))
        self.w += float(np.clip(w_cmd - self.w, -cfg.turn_accel * dt, cfg.turn_accel * dt))
        ds, dth = self.v * dt, self.w * dt
        nx = self.x + ds * math.cos(self.phi + 0.5 * dth)
        ny = self.y + ds * math.sin(self.phi + 0.5 * dth)
        clear = self.world.grid.clearance_at(np.array([[nx, ny], [self.x, self.y]]))
        if clear[0] < cfg.radius and clear[0] <= clear[1] and ds > 0.0:
            self.v, ds = 0.0, 0.0  # would touch a wall: stop (and replan if it lasts)
            self.blocked_s += dt
            if self.blocked_s > 3.0:
                self.goal = self._new_goal(rng)
                self.blocked_s = 0.0
        else:
            self.x, self.y = nx, ny
            self.blocked_s = 0.0
        self.phi = _wrap(self.phi + dth)
        self._odometry(ds, dth, dt)

    def _odometry(self, ds: float, dth: float, dt: float) -> None:
        oc, rng = self.cfg.odometry, self.odom_rng
        ds_m = ds * self.scale_v + oc.noise_ds_per_sqrt_m * math.sqrt(abs(ds)) * float(rng.normal())
        sd = math.sqrt(oc.noise_dth_per_sqrt_rad ** 2 * abs(dth) + oc.noise_dth_per_sqrt_m ** 2 * abs(ds))
        dth_m = dth * self.scale_w + self.curv_bias * ds + sd * float(rng.normal())
        x, y, phi = self.odom
        self.odom = np.array([x + ds_m * math.cos(phi + 0.5 * dth_m),
                              y + ds_m * math.sin(phi + 0.5 * dth_m), _wrap(phi + dth_m)])
        self.odom_v, self.odom_w = ds_m / dt, dth_m / dt

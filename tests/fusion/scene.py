"""A tiny ray-cast scene for pipeline tests: legs (circles) walking in a round room, seen by
lasers mounted on a moving robot. Independent of the project's simulator (its own geometry)."""

from __future__ import annotations

import math

import numpy as np

from drow_detect.scan import Scan
from drow_detect.poses import Pose, compose

N_BEAMS, FOV = 450, math.radians(225.0)
LEG_R, LEG_GAP, ROOM_R = 0.07, 0.3, 9.0


def legs(centre: tuple[float, float]) -> list[tuple[float, float]]:
    """Two leg circles of one person at `centre` (odom), side by side along y."""
    x, y = centre
    return [(x, y - LEG_GAP / 2), (x, y + LEG_GAP / 2)]


def render(laser: Pose, circles: list[tuple[float, float]], stamp: float, frame_id: str,
           seq: int) -> Scan:
    """The scan of a laser at `laser` (odom) of `circles` (radius LEG_R) inside a round wall of
    radius ROOM_R around the odom origin."""
    a0 = -FOV / 2
    inc = FOV / (N_BEAMS - 1)
    ang = laser[2] + a0 + inc * np.arange(N_BEAMS)
    d = np.stack([np.cos(ang), np.sin(ang)], 1)
    o = np.array(laser[:2])
    # the wall: the far root of |o + t d| = R
    b = d @ o
    r = -b + np.sqrt(b * b - (o @ o - ROOM_R ** 2))
    for cx, cy in circles:
        oc = o - np.array([cx, cy])
        bb = d @ oc
        disc = bb * bb - (oc @ oc - LEG_R ** 2)
        t = -bb - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc > 0) & (t > 0)
        r = np.where(hit & (t < r), t, r)
    return Scan(r, a0, inc, 0.05, 29.0, stamp=stamp, frame_id=frame_id, seq=seq)


def robot_pose(t: float) -> Pose:
    """The robot base drives slowly along x, turning a little."""
    return (-1.0 + 0.3 * t, 0.2 * math.sin(0.3 * t), 0.1 * t)


def person(t: float) -> tuple[float, float]:
    """A person walking along y at 0.6 m/s, 2.5 m ahead of the start."""
    return (1.8, -1.5 + 0.6 * t)


def laser_scan(t: float, mount: Pose, frame_id: str, seq: int,
               people=(person,), base=robot_pose) -> Scan:
    """The scan at time t of the laser at `mount` on the robot at `base(t)`."""
    return render(compose(base(t), mount), [c for p in people for c in legs(p(t))], t,
                  frame_id, seq)


def person_behind(t: float) -> tuple[float, float]:
    """A second person behind the robot's start, walking the other way along y."""
    return (-3.6, 1.2 - 0.5 * t)


FRONT: Pose = (0.3, 0.0, 0.0)
BACK: Pose = (-0.3, 0.05, math.pi)

"""Wheelchairs, walkers and persons: their cross-sections at the laser height and how they move.

Shapes (own frame: x forward, origin = the annotated centre):
- wheelchair (0.65 x 1.1 m footprint, centre of the footprint): two spoked rear wheels (tyre
  sections at the two ends of the wheel's chord at laser height, see-through spokes between),
  the front frame tubes and cross-brace, and the occupant's lower legs (a parked chair is empty);
  a powered chair is a low dark base box instead of spoked wheels;
- walker (rollator, 0.6 x 0.7 m frame, centre of the frame): four thin tubes, the user's legs
  walking behind it;
- person (midpoint of the legs): two legs with a walking gait, or one wide skirt/coat section.

Motion: each agent walks to goals along planner fields, steers away from the others and the
robot, slows when turning, stops at goals for a while; some are parked/standing all recording.

Laser height h (0.15-0.5 m; at the default 0.37 m every body is exactly what it always was): the
wheelchair's rear-wheel chord follows h; legs are ankles low down (thinner, with the feet below
0.16 m), calves at 0.25-0.45 m, knees/thighs above; their walking swing grows towards the floor
(a leg swings from the hip, about 0.9 m up). Parts that exist only at some heights - a chair's
front castors and footplates with the occupant's feet low down, the seat front and thighs at
the top of the range, a rollator's wheels low down - and the object variants of
`variety.objects` (3-wheel rollators, baskets, chair sizes, transit chairs, attendants, leg
rests, legs together, long coats) draw from the recording's own `bodies` stream, after today's
body was drawn from the agents stream, so the agents' motion never depends on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaluation.sim.config import DEFAULT_MOUNT_HEIGHT, AgentsConfig, ClassConfig, ObjectVarietyConfig
from evaluation.sim.shapes import MAT, Shapes
from evaluation.sim.world import World


@dataclass
class Body:
    """The rigid part of an agent's shape plus its legs (base positions, radii, gait amplitude)."""

    shapes: Shapes
    legs: list[tuple[float, float, float, float]]  # (x, y, r, gait sign * amplitude gain)
    tags: tuple[str, ...] = ()  # the variants applied by `vary_body`


H0 = DEFAULT_MOUNT_HEIGHT
HIP = 0.9  # legs swing from the hip: the fore-aft amplitude at height h scales with HIP - h


def leg_scale(h: float) -> float:
    """Leg radius at height h relative to the calf at 0.37 m (ankle 0.7 at 0.15, thigh 1.15 at 0.5)."""
    if h == H0 or 0.25 <= h <= 0.45:
        return 1.0
    if h < 0.25:
        return 1.0 - 0.3 * (0.25 - h) / 0.1 if h > 0.15 else 0.7
    return 1.0 + 0.15 * min(h - 0.45, 0.05) / 0.05


def gait_scale(h: float) -> float:
    return 1.0 if h == H0 else (HIP - h) / (HIP - H0)


def wheelchair_body(rng: np.random.Generator, occupied: bool, h: float = H0) -> Body:
    sh = Shapes()
    half_w = rng.uniform(0.29, 0.33)
    if rng.random() < 0.2:  # powered wheelchair: a low, dark base between small wheels
        sh.box(-0.1, 0.0, rng.uniform(0.55, 0.7), 2 * half_w - 0.06, "dark")
        sh.circle(-0.3, half_w - 0.03, 0.04, "dark").circle(-0.3, -half_w + 0.03, 0.04, "dark")
    else:
        axle, wr = rng.uniform(-0.28, -0.2), rng.uniform(0.28, 0.31)  # rear wheel axle, radius
        half_chord = math.sqrt(max(wr ** 2 - (h - wr) ** 2, 0.01))
        for side in (-1.0, 1.0):
            y = side * (half_w - 0.02)
            sh.circle(axle - half_chord, y, 0.022).circle(axle + half_chord, y, 0.022)  # tyre
            sh.segment(axle - half_chord + 0.03, y, axle + half_chord - 0.03, y, "spokes")
            sh.circle(axle + half_chord * 0.7, side * (half_w + 0.005), 0.01, "shiny")  # push rim
    tube_x = rng.uniform(0.2, 0.3)
    for side in (-1.0, 1.0):
        sh.circle(tube_x, side * (half_w - 0.09), 0.012, "shiny")  # front frame / footrest hanger
        sh.circle(-0.05, side * 0.18, 0.01, "shiny")  # cross-brace
    legs: list[tuple[float, float, float, float]] = []
    if occupied:
        lx, sep, r = rng.uniform(0.3, 0.38), rng.uniform(0.08, 0.13), rng.uniform(0.05, 0.07)
        if rng.random() < 0.15:  # a blanket over the knees hangs in front of the shins
            sh.segment(lx + 0.06, -0.2, lx + 0.06, 0.2, "dark" if rng.random() < 0.5 else "matte")
        else:
            legs = [(lx, sep, r, 0.0), (lx + rng.uniform(-0.05, 0.05), -sep, r, 0.0)]
            if h != H0:
                legs = [(x, y, rr * leg_scale(h), g) for x, y, rr, g in legs]
    return Body(sh, legs)


def walker_body(rng: np.random.Generator, h: float = H0) -> Body:
    sh = Shapes()
    hw, hl = rng.uniform(0.27, 0.31), rng.uniform(0.32, 0.36)
    mat = "shiny" if rng.random() < 0.4 else "matte"
    r = rng.uniform(0.011, 0.016)
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            sh.circle(sx * hl, sy * (hw - (0.03 if sx > 0 else 0.0)), r, mat)
    lx = -hl - rng.uniform(0.12, 0.25)
    sep, lr = rng.uniform(0.08, 0.12), rng.uniform(0.05, 0.07)
    if h != H0:
        lr *= leg_scale(h)
    return Body(sh, [(lx, sep, lr, 0.5), (lx, -sep, lr, -0.5)])


def person_body(rng: np.random.Generator, h: float = H0) -> Body:
    if rng.random() < 0.1:  # long skirt or coat: one wide section
        return Body(Shapes().circle(0.0, 0.0, rng.uniform(0.17, 0.25),
                                    "dark" if rng.random() < 0.3 else "matte"), [])
    sep, r = rng.uniform(0.07, 0.12), rng.uniform(0.05, 0.075)
    if h != H0:
        r *= leg_scale(h)
    return Body(Shapes(), [(0.0, sep, r, 1.0), (0.0, -sep, r, -1.0)])


def _u(rng: np.random.Generator, a: float, b: float) -> float:
    return float(rng.uniform(a, b))


def vary_body(body: Body, cls: str, rng: np.random.Generator, var: ObjectVarietyConfig,
              h: float, occupied: bool) -> Body:
    """Today's `body` of class `cls` with the height-only parts and the `variety.objects` variants
    (draws from `rng`, the bodies stream; a fixed number of draws per agent and class)."""
    u = rng.random(8)  # the variant dice, always drawn, so one variant never shifts another
    sh = Shapes(list(body.shapes.circles), list(body.shapes.segments))
    legs = list(body.legs)
    tags: list[str] = []
    if cls == "wheelchair":
        powered = any(m == MAT["dark"] and r == 0.04 for _, _, r, m in sh.circles)
        if u[0] < var.wheelchair_scale_p:  # sizes: paediatric/narrow to bariatric, long recliners
            sw, sl = _u(rng, *var.wheelchair_width_scale), _u(rng, *var.wheelchair_length_scale)
            sh.circles = [(x * sl, y * sw, r, m) for x, y, r, m in sh.circles]
            sh.segments = [(a * sl, b * sw, c * sl, d * sw, m) for a, b, c, d, m in sh.segments]
            legs = [(x * sl, y * min(sw, 1.1), r, g) for x, y, r, g in legs]
            tags.append("resized")
        else:
            sl = 1.0
        if u[1] < var.wheelchair_transit_p and not powered:  # transit chair: small rear wheels
            wr = _u(rng, 0.15, 0.2)
            tyres = [c for c in sh.circles if c[2] == 0.022]
            tags.append("transit")
            if tyres:
                axle = 0.5 * (min(c[0] for c in tyres) + max(c[0] for c in tyres))
                ty = max(abs(c[1]) for c in tyres)  # push rims sit outside the tyres
                keep = [c for c in sh.circles if c[2] != 0.022 and not (c[2] == 0.01 and abs(c[1]) > ty)]
                sh.segments = [s for s in sh.segments if s[4] != MAT["spokes"]]
                ys = sorted({c[1] for c in tyres})
                sh.circles = keep
                if h < 2 * wr:
                    half = math.sqrt(max(wr ** 2 - (h - wr) ** 2, 1e-4))
                    for y in ys:
                        sh.circle(axle - half, y, 0.02).circle(axle + half, y, 0.02)
                        sh.segment(axle - half + 0.025, y, axle + half - 0.025, y, "spokes")
        front = max((c[0] for c in sh.circles), default=0.25)
        half_w = max((abs(c[1]) for c in sh.circles), default=0.3)
        # height-only parts (never at 0.25-0.44 m, the band that holds the default 0.37 m)
        if h < 0.22 and not powered:  # front castors (radius 0.06-0.1) and the footplates
            rc = _u(rng, 0.06, 0.1)
            if h < 2 * rc:
                half = math.sqrt(max(rc ** 2 - (h - rc) ** 2, 1e-4))
                for side in (-1.0, 1.0):
                    sh.segment(front - half, side * (half_w - 0.06), front + half, side * (half_w - 0.06))
        if h < 0.22:  # footplates ahead of the front frame, the occupant's feet on them
            px = front + _u(rng, 0.12, 0.2)
            sh.segment(px, -0.18, px, -0.02, "dark").segment(px, 0.02, px, 0.18, "dark")
            if occupied and h > 0.12:
                for side in (-1.0, 1.0):
                    sh.box(px - 0.06, side * 0.1, 0.22, 0.09, "dark" if u[2] < 0.5 else "matte")
        if h > 0.44 and occupied:  # the seat front and the occupant's knees/thighs
            sx = front - _u(rng, 0.0, 0.08)
            sh.segment(sx, -half_w + 0.08, sx, half_w - 0.08, "dark")
        if u[3] < var.wheelchair_leg_rest_p and occupied and legs:  # legs stretched forward
            lx = max(x for x, _, _, _ in legs)
            reach = _u(rng, 0.25, 0.4)
            legs = []
            tags.append("leg_rest")
            for side in (-1.0, 1.0):
                y = side * _u(rng, 0.08, 0.12)
                sh.segment(lx - 0.05, y, lx + reach, y, "matte")
        if u[4] < var.wheelchair_attendant_p:  # a caregiver at the push handles
            back = min([c[0] for c in sh.circles] + [min(q[0], q[2]) for q in sh.segments] + [-0.45 * sl])
            tags.append("attendant")
            ax, sep, r = back - _u(rng, 0.2, 0.35), _u(rng, 0.08, 0.12), _u(rng, 0.05, 0.075)
            legs += [(ax, sep, r * leg_scale(h), 0.5), (ax, -sep, r * leg_scale(h), -0.5)]
    elif cls == "walker":
        tubes = list(sh.circles)
        hl = max(abs(c[0]) for c in tubes)
        if u[0] < var.walker_three_wheel_p:  # tri-walker: one front wheel, rear tubes spread wider
            rear = [c for c in tubes if c[0] < 0]
            r, m = rear[0][2], rear[0][3]
            sh.circles = rear + [(hl + _u(rng, 0.0, 0.06), 0.0, r * 1.3, m)]
            tags.append("three_wheel")
        if u[1] < var.walker_basket_p and 0.38 <= h <= 0.55:  # a bag/basket hung under the seat
            bw = _u(rng, 0.3, 0.42)
            sh.box(_u(rng, -0.05, 0.1), 0.0, _u(rng, 0.15, 0.25), bw, "dark" if u[2] < 0.5 else "matte")
            tags.append("basket")
        if h < 0.2:  # the wheels (radius 0.08-0.1, 2-3 cm wide) instead of the tubes
            rw = _u(rng, 0.08, 0.1)
            half = math.sqrt(max(rw ** 2 - (h - rw) ** 2, 1e-4)) if h < 2 * rw else 0.0
            if half > 0:
                sh.circles = [(x, y, max(r, 0.012), m) for x, y, r, m in sh.circles]
                for x, y, _, m in list(sh.circles):
                    sh.segment(x - half, y, x + half, y, "dark")
    else:  # person
        if legs and u[0] < var.person_long_coat_p:  # long skirt/coat whose hem is below the laser
            hem = _u(rng, 0.1, 0.6)
            if hem < h:
                sh.circle(0.0, 0.0, _u(rng, 0.17, 0.25), "dark" if u[1] < 0.3 else "matte")
                legs = []
                tags.append("long_coat")
        if legs and u[2] < var.person_legs_together_p:  # standing/walking with legs together
            r = legs[0][2]
            sep = r + _u(rng, 0.0, 0.015)
            legs = [(x, math.copysign(sep, y), rr, g * 0.4) for x, y, rr, g in legs]
            tags.append("legs_together")
        if legs and h < 0.16:  # the feet: the legs' sections reach forward
            legs = [(x + 0.04, y, rr * 1.2, g) for x, y, rr, g in legs]
    return Body(sh, legs, tuple(tags))


def _variant_name(cls: str, body: Body) -> str:
    """A short description of a body: the class, then '+variant' per variant applied, and for a
    person whether the laser sees legs or one blob (e.g. 'walker+three_wheel+basket',
    'person:blob+long_coat')."""
    name = cls
    if cls == "person":
        name += ":legs" if body.legs else ":blob"
    return "+".join((name,) + body.tags)


class Population:
    """All agents of a recording, as arrays (positions, headings, speeds, goals, timers)."""

    GAIT_GAIN = 0.17  # leg fore-aft amplitude (m) per m/s, at 37 cm
    GAIT_MAX = 0.24
    STEP_M = 0.65  # step length: stride frequency = speed / (2 * STEP_M)
    ACCEL = 0.8

    def __init__(self, rng: np.random.Generator, world: World, cfg: AgentsConfig,
                 robot_xy: np.ndarray, robot_radius: float, height: float = H0,
                 variety: ObjectVarietyConfig | None = None,
                 bodies_rng: np.random.Generator | None = None) -> None:
        self.cfg = cfg
        self.world = world
        classes: list[str] = []
        for name in ("wheelchair", "walker", "person"):
            lo, hi = getattr(cfg, name).count
            classes += [name] * int(rng.integers(lo, hi + 1))
        n = len(classes)
        self.n = n
        self.cls = np.array(classes, dtype=object)
        self.ids = np.arange(1, n + 1)
        ccfg: list[ClassConfig] = [getattr(cfg, c) for c in classes]
        self.radius = np.array([c.radius for c in ccfg])
        self.turn_rate = np.array([c.turn_rate for c in ccfg])
        self.pref_speed = np.array([rng.uniform(*c.speed) for c in ccfg])
        self.static = np.array([rng.random() < c.static_fraction for c in ccfg], bool)
        self.pos = np.zeros((n, 2))
        self.heading = rng.uniform(-math.pi, math.pi, n)
        self.speed = np.zeros(n)
        self.vel = np.zeros((n, 2))
        self.phase = rng.uniform(0, 2 * math.pi, n)
        self.stop_left = np.zeros(n)
        self.blocked_s = np.zeros(n)
        self.goal = np.zeros(n, np.intp)
        self._spawn(rng, robot_xy, robot_radius)
        for i in range(n):
            self.goal[i] = self._new_goal(rng, i, robot_xy)
            if not self.static[i] and rng.random() < 0.3:
                self.stop_left[i] = rng.uniform(*ccfg[i].stop_s)
        # bodies, packed into arrays with an owner index per primitive
        circles, cown, cmat, gait, segs, sown, smat = [], [], [], [], [], [], []
        vary = bodies_rng is not None and (
            (variety is not None and variety != ObjectVarietyConfig()) or not 0.25 <= height <= 0.44)
        var = variety if variety is not None else ObjectVarietyConfig()
        self.variant = np.zeros(n, dtype=object)  # a short name of each agent's body (for tests/plots)
        for i, c in enumerate(classes):
            occupied = True
            if c == "wheelchair":
                occupied = not (self.static[i] and rng.random() < 0.6)
                body = wheelchair_body(rng, occupied=occupied, h=height)
            elif c == "walker":
                body = walker_body(rng, h=height)
            else:
                body = person_body(rng, h=height)
            if vary:
                body = vary_body(body, c, bodies_rng, var, height, occupied)
            self.variant[i] = _variant_name(c, body)
            for x, y, r, m in body.shapes.circles:
                circles.append((x, y, r)); cown.append(i); cmat.append(m); gait.append(0.0)
            for x, y, r, g in body.legs:
                circles.append((x, y, r)); cown.append(i); cmat.append(0); gait.append(g)
            for x0, y0, x1, y1, m in body.shapes.segments:
                segs.append((x0, y0, x1, y1)); sown.append(i); smat.append(m)
        self.c_local = np.array(circles, dtype=np.float64).reshape(-1, 3)
        self.c_owner = np.array(cown, dtype=np.intp)
        self.c_mat = np.array(cmat, dtype=np.intp)
        self.c_gait = np.array(gait, dtype=np.float64)
        self.s_local = np.array(segs, dtype=np.float64).reshape(-1, 4)
        self.s_owner = np.array(sown, dtype=np.intp)
        self.s_mat = np.array(smat, dtype=np.intp)
        # standing people put one foot a little ahead
        self.stance = rng.normal(0.0, 0.04, n)
        if height != H0:
            self.c_gait = self.c_gait * gait_scale(height)
            self.stance = self.stance * gait_scale(height)

    # -- set-up ---------------------------------------------------------------------------

    def _spawn(self, rng: np.random.Generator, robot_xy: np.ndarray, robot_radius: float) -> None:
        planner = self.world.planner
        near = np.flatnonzero(np.hypot(*(planner.node_xy - robot_xy).T) < 1.5 * self.cfg.near_robot_m)
        placed: list[tuple[np.ndarray, float]] = [(robot_xy, robot_radius + 0.5)]
        for i in range(self.n):
            for attempt in range(200):
                pool = near if (near.size and rng.random() < self.cfg.near_robot_goal_p) \
                    else np.arange(planner.n_nodes)
                xy = planner.node_xy[int(rng.choice(pool))] + rng.uniform(-0.1, 0.1, 2)
                if self.world.grid.clearance_at(xy)[0] < self.radius[i] + 0.05:
                    continue
                if all(math.hypot(*(xy - p)) > r + self.radius[i] + 0.2 for p, r in placed):
                    break
            self.pos[i] = xy
            placed.append((xy, float(self.radius[i])))

    def _new_goal(self, rng: np.random.Generator, i: int, robot_xy: np.ndarray) -> int:
        goals = self.world.goals
        if rng.random() < self.cfg.near_robot_goal_p:
            near = self.world.goals_near(robot_xy, self.cfg.near_robot_m)
            if near.size:
                goals = near
        far = goals[np.hypot(*(self.world.planner.node_xy[goals] - self.pos[i]).T) > 1.0]
        return int(rng.choice(far if far.size else goals))

    # -- motion ---------------------------------------------------------------------------

    def step(self, rng: np.random.Generator, dt: float, robot_xy: np.ndarray,
             robot_radius: float) -> None:
        """Advance every agent by dt: steer to the goal and away from others, move, collide."""
        n = self.n
        if n == 0:
            return
        planner = self.world.planner
        others_xy = np.vstack([self.pos, robot_xy[None, :]])
        others_r = np.append(self.radius, robot_radius)
        diff = self.pos[:, None, :] - others_xy[None, :, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        np.fill_diagonal(dist[:, :n], np.inf)
        gap = dist - self.radius[:, None] - others_r[None, :]
        w = np.clip((self.cfg.repulsion_m - gap) / self.cfg.repulsion_m, 0.0, None) ** 2
        rep = (diff / np.maximum(dist, 1e-6)[..., None] * w[..., None]).sum(axis=1)

        moving = ~self.static & (self.stop_left <= 0.0)
        target_speed = np.zeros(n)
        desired = self.heading.copy()
        for i in np.flatnonzero(moving):
            tgt = planner.step_target(self.pos[i], int(self.goal[i]))
            d = tgt - self.pos[i]
            dn = math.hypot(d[0], d[1])
            gd = planner.node_xy[self.goal[i]] - self.pos[i]
            to_goal = math.hypot(gd[0], gd[1])
            if to_goal < 0.35:  # arrived: maybe stop, then pick the next goal
                c = getattr(self.cfg, self.cls[i])
                if rng.random() < c.stop_prob:
                    self.stop_left[i] = rng.uniform(*c.stop_s)
                self.goal[i] = self._new_goal(rng, i, robot_xy)
                continue
            v = d / max(dn, 1e-6) + 1.2 * rep[i]
            desired[i] = math.atan2(v[1], v[0])
            target_speed[i] = self.pref_speed[i] * min(1.0, 0.4 + to_goal / 1.5)
        err = (desired - self.heading + math.pi) % (2 * math.pi) - math.pi
        turn = np.clip(err, -self.turn_rate * dt, self.turn_rate * dt)
        self.heading = self.heading + turn
        target_speed *= np.clip(np.cos(err), 0.0, 1.0) ** 2
        # standing people shift and turn a little
        idle = ~moving
        self.heading[idle] += rng.normal(0.0, 0.02, int(idle.sum())) * (self.cls[idle] == "person")
        self.speed += np.clip(target_speed - self.speed, -self.ACCEL * dt, self.ACCEL * dt)
        step = self.speed[:, None] * np.stack([np.cos(self.heading), np.sin(self.heading)], 1) * dt
        new = self.pos + step
        # collisions: walls/furniture (clearance) and the others (no getting closer when in contact)
        clear_new = self.world.grid.clearance_at(new)
        ok = (clear_new >= self.radius) | (clear_new > self.world.grid.clearance_at(self.pos))
        ndiff = new[:, None, :] - others_xy[None, :, :]
        ndist = np.hypot(ndiff[..., 0], ndiff[..., 1])
        np.fill_diagonal(ndist[:, :n], np.inf)
        contact = ndist < (self.radius[:, None] + others_r[None, :])
        ok &= ~(contact & (ndist < dist)).any(axis=1)
        self.pos = np.where(ok[:, None], new, self.pos)
        self.vel = np.where(ok[:, None], step / dt, 0.0)
        self.speed = np.where(ok, self.speed, 0.0)
        self.blocked_s = np.where(ok | ~moving, 0.0, self.blocked_s + dt)
        for i in np.flatnonzero(self.blocked_s > self.cfg.replan_blocked_s):
            self.goal[i] = self._new_goal(rng, i, robot_xy)
            self.blocked_s[i] = 0.0
        self.stop_left = np.maximum(self.stop_left - dt, 0.0)
        stride_hz = self.speed / (2.0 * self.STEP_M)
        self.phase = (self.phase + 2 * math.pi * stride_hz * dt) % (2 * math.pi)

    # -- what the laser sees --------------------------------------------------------------

    def primitives(self) -> tuple[np.ndarray, np.ndarray]:
        """World circles (k, 3) and segments (m, 4) of all agents at the current state."""
        amp = np.minimum(self.GAIT_GAIN * self.speed, self.GAIT_MAX)
        lx = self.c_local[:, 0] + self.c_gait * (amp * np.sin(self.phase))[self.c_owner] \
            + (self.c_gait != 0) * np.sign(self.c_gait) * self.stance[self.c_owner]
        ly = self.c_local[:, 1]
        h = self.heading[self.c_owner]
        c, s = np.cos(h), np.sin(h)
        p = self.pos[self.c_owner]
        circles = np.stack([p[:, 0] + c * lx - s * ly, p[:, 1] + s * lx + c * ly,
                            self.c_local[:, 2]], axis=1)
        h = self.heading[self.s_owner]
        c, s = np.cos(h), np.sin(h)
        p = self.pos[self.s_owner]
        sl = self.s_local
        segs = np.stack([p[:, 0] + c * sl[:, 0] - s * sl[:, 1], p[:, 1] + s * sl[:, 0] + c * sl[:, 1],
                         p[:, 0] + c * sl[:, 2] - s * sl[:, 3], p[:, 1] + s * sl[:, 2] + c * sl[:, 3]],
                        axis=1)
        return circles, segs

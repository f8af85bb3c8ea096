"""Sensor, object and clutter variety (`variety` in the config; `config/sim_varied.yaml`).

The shipped defaults must write exactly today's recordings: a stored hash of a tiny recording
(computed from the code before the variety existed) pins that down.
"""

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from drow_detect.yaml_config import load_config
from evaluation.sim.agents import Population, leg_scale, person_body, vary_body, walker_body, wheelchair_body
from evaluation.sim.config import ObjectVarietyConfig, SimConfig
from evaluation.sim.furniture import chair
from evaluation.sim.raycast import BeamGeometry, cast
from drow_detect.data.ground_truth import GtFrame
from evaluation.sim.simulator import Recording
from evaluation.sim.variety import beam_layout, fov_deg

REPO = Path(__file__).resolve().parents[2]
VARIED = load_config(SimConfig, REPO / "config" / "sim_varied.yaml")
TODAY_HASH = "9290293a8dabcd0f449235a0ffb395a9e1c448c17db8d0bdd2927fcf52f754ce"  # test split, seed 5, 40 scans


def _with(cfg: SimConfig, **sections) -> SimConfig:
    data = json.loads(cfg.model_dump_json())
    for path, value in sections.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return SimConfig.model_validate_json(json.dumps(data))


def _repr_before_returns(gt: GtFrame) -> str:
    """repr(gt) as GtFrame and GtObject wrote it before they had `returns` and `unlabelled`."""
    objs = ", ".join(f"GtObject(id={o.id!r}, cls={o.cls!r}, x={o.x!r}, y={o.y!r}, vx={o.vx!r}, "
                     f"vy={o.vy!r})" for o in gt.objects)
    objs = f"({objs},)" if len(gt.objects) == 1 else f"({objs})"
    return f"GtFrame(seq={gt.seq!r}, t={gt.t!r}, objects={objs})"


def test_defaults_reproduce_todays_recording():
    h = hashlib.sha256()
    rec = Recording(load_config(SimConfig, REPO / "config" / "sim.yaml"), "test", 5, 0)
    for f in rec.frames(40):
        h.update(np.asarray(f.scan.ranges).tobytes())
        # the ground truth as it was when the hash was taken: before objects carried their
        # returns and frames their unlabelled objects (which add to it, change nothing else)
        h.update(f"({f.scan.stamp!r}, {f.scan.seq!r}, {_repr_before_returns(f.gt)}, "
                 f"{f.odom!r})".encode())
    assert h.hexdigest() == TODAY_HASH


def test_varied_profile_has_the_keys_of_sim_yaml():
    base = json.loads(SimConfig().model_dump_json())
    varied = json.loads(VARIED.model_dump_json())
    assert set(base) == set(varied)
    assert {k: v for k, v in varied.items() if k != "variety"} == {k: v for k, v in base.items() if k != "variety"}


def test_beam_layout():
    assert beam_layout(0.5, 224.5, False) == (450, -112.25, 0.5)
    n, amin, inc = beam_layout(0.5, 270.0, True)  # the MiR: +135 deg, -0.5 deg, 541 beams
    assert (n, amin, inc) == (541, 135.0, -0.5)
    n, amin, inc = beam_layout(1.0, 360.0, False)
    assert n == 360 and inc == 1.0 and abs(inc) * (n - 1) < 360


def test_varied_recordings_differ_in_geometry_and_height():
    sensors = [Recording(VARIED, "train", 3, k).sensor for k in range(8)]
    assert len({s.n_beams for s in sensors}) >= 6
    assert len({round(s.mount_height, 3) for s in sensors}) >= 6
    assert any(s.angle_increment_deg < 0 for s in sensors) and any(s.angle_increment_deg > 0 for s in sensors)
    for s in sensors:
        assert 0.25 <= abs(s.angle_increment_deg) <= 1.0 + 1e-9
        assert 180.0 - 1.0 <= fov_deg(s) <= 360.0
        assert abs(s.angle_increment_deg) * (s.n_beams - 1) <= 360.0
        centre = s.angle_min_deg + 0.5 * (s.n_beams - 1) * s.angle_increment_deg
        assert abs(centre) < 1e-6 or fov_deg(s) == 360.0  # fans are centred straight ahead
        assert 5.6 <= s.range_max <= 30.0 and 0.15 <= s.mount_height <= 0.5
    rec = Recording(VARIED, "train", 3, 1)
    f = next(iter(rec.frames(1)))
    assert f.scan.n_beams == rec.sensor.n_beams
    assert math.isclose(f.scan.angle_increment, math.radians(rec.sensor.angle_increment_deg))


def test_sensor_variety_does_not_change_the_agents_motion():
    """Only the sensor varies (no object/clutter variety): the agents' true states are today's."""
    only_sensor = _with(VARIED, variety__objects={}, variety__clutter={})
    ra, rb = Recording(SimConfig(), "val", 2, 0), Recording(only_sensor, "val", 2, 0)
    assert rb.sensor != ra.sensor
    for fa, fb in zip(ra.frames(60), rb.frames(60)):
        assert fa.truth.objects == fb.truth.objects and fa.base_pose == fb.base_pose


@pytest.mark.parametrize("codes", [{"zero": 1.0}, {"nan": 1.0}, {"above_max": 1.0}, {"below_min": 1.0},
                                   {"zero": 0.5, "nan": 0.3, "above_max": 0.2}])
def test_no_return_encodings(codes):
    cfg = SimConfig.model_validate({"sensor": {"no_return_codes": codes, "range_min": 0.03}})
    ra, rb = Recording(SimConfig(), "test", 1, 0), Recording(cfg, "test", 1, 0)
    seen = {"zero": 0, "nan": 0, "above_max": 0, "below_min": 0}
    for fa, fb in zip(ra.frames(30), rb.frames(30)):
        assert np.array_equal(fa.scan.valid, fb.scan.valid)  # same returns, same sensor draws
        v = fa.scan.valid
        assert np.array_equal(fa.scan.ranges[v], fb.scan.ranges[v])
        r = fb.scan.ranges[~v]
        assert not np.isinf(r).any()
        with np.errstate(invalid="ignore"):
            seen["zero"] += int((r == 0).sum())
            seen["nan"] += int(np.isnan(r).sum())
            seen["above_max"] += int((r > fb.scan.range_max).sum())
            seen["below_min"] += int(((r > 0) & (r < fb.scan.range_min)).sum())
        assert fa.gt == fb.gt
    for code, share in codes.items():
        assert seen[code] > 0, code
    assert sum(seen.values()) == sum(seen[c] for c in codes)


def test_varied_recordings_write_several_codes():
    found = set()
    for k in range(10):
        rec = Recording(VARIED, "train", 0, k)
        found |= {c for c, w in rec.sensor.no_return_codes.items() if w > 0}
    assert {"zero", "inf", "above_max"} <= found and len(found) >= 4


def test_veiling_and_edge_mask():
    from evaluation.real_stats import edge_stats

    veil = SimConfig.model_validate({"sensor": {"veil_p": 1.0, "edge_mask_deg": 5.0}})
    ra, rb = Recording(SimConfig(), "test", 2, 0), Recording(veil, "test", 2, 0)
    ea = eb = 0
    for fa, fb in zip(ra.frames(40), rb.frames(40)):
        ea += edge_stats(fa.scan)[1]
        eb += edge_stats(fb.scan)[1]
        assert not fb.scan.valid[:10].any() and not fb.scan.valid[-10:].any()
    assert eb > 1.3 * ea
    assert ra.streams.sensor.bit_generator.state == rb.streams.sensor.bit_generator.state


def _returns(shapes, x=2.0, n=450, inc=0.5):
    geom = BeamGeometry(n, math.radians(-inc * (n - 1) / 2), math.radians(inc), 29.95)
    circles = np.array([(c[0] + x, c[1], c[2]) for c in shapes.circles]).reshape(-1, 3)
    segs = np.array([(s[0] + x, s[1], s[2] + x, s[3]) for s in shapes.segments]).reshape(-1, 4)
    return int(np.isfinite(cast(geom, 0.0, 0.0, 0.0, circles, segs).dist).sum())


def _shapes(body):
    from evaluation.sim.shapes import Shapes

    sh = Shapes(list(body.shapes.circles), list(body.shapes.segments))
    for x, y, r, _ in body.legs:
        sh.circle(x, y, r)
    return sh


ALL = ObjectVarietyConfig(walker_three_wheel_p=1.0, walker_basket_p=1.0, wheelchair_scale_p=1.0,
                          wheelchair_transit_p=1.0, wheelchair_attendant_p=1.0, wheelchair_leg_rest_p=1.0,
                          person_legs_together_p=1.0, person_long_coat_p=1.0)


def test_object_variants_and_their_returns():
    rng, bodies = np.random.default_rng(1), np.random.default_rng(2)
    # 3-wheel rollator with a basket, seen at 0.45 m
    w = vary_body(walker_body(rng, h=0.45), "walker", bodies, ALL, 0.45, True)
    frame_tubes = [c for c in w.shapes.circles]
    assert len(frame_tubes) == 3 and len(w.shapes.segments) == 4 and len(w.legs) == 2
    assert w.tags == ("three_wheel", "basket")
    assert 6 <= _returns(_shapes(w)) <= 60
    # wheelchair: attendant's legs behind, leg rests forward, small transit wheels
    c = vary_body(wheelchair_body(rng, True, h=0.45), "wheelchair", bodies, ALL, 0.45, True)
    assert set(c.tags) == {"resized", "transit", "leg_rest", "attendant"}
    assert len(c.legs) == 2 and min(x for x, *_ in c.legs) < -0.55  # the attendant, behind the chair
    assert not any(s[4] == 4 for s in c.shapes.segments)  # no spokes seen: transit wheels end below 0.4 m
    assert 8 <= _returns(_shapes(c)) <= 120
    # person in a long coat (hem below the laser: one blob) or with legs together
    hits = {"blob": 0, "together": 0}
    for _ in range(30):
        p = vary_body(person_body(rng, h=0.45), "person", bodies, ALL, 0.45, True)
        if not p.legs:
            hits["blob"] += 1
            assert p.shapes.circles[0][2] >= 0.17
        else:
            hits["together"] += 1
            (_, y0, r0, _), (_, y1, r1, _) = p.legs
            assert abs(y0 - y1) <= r0 + r1 + 0.031  # touching (within 3 cm)
        assert 4 <= _returns(_shapes(p)) <= 60
    assert hits["blob"] > 0 and hits["together"] > 0


def test_height_changes_legs_wheels_and_furniture():
    assert leg_scale(0.15) < leg_scale(0.37) == 1.0 < leg_scale(0.5)
    lo = wheelchair_body(np.random.default_rng(4), True, h=0.15)
    mid = wheelchair_body(np.random.default_rng(4), True, h=0.37)
    tyre = lambda b: sorted(c[0] for c in b.shapes.circles if c[2] == 0.022)  # noqa: E731
    assert tyre(lo)[-1] - tyre(lo)[0] != pytest.approx(tyre(mid)[-1] - tyre(mid)[0])
    low = vary_body(lo, "wheelchair", np.random.default_rng(5), ObjectVarietyConfig(), 0.15, True)
    assert len(low.shapes.segments) > len(lo.shapes.segments)  # castors, footplates, feet
    cfg = SimConfig().world
    legs = chair(np.random.default_rng(6), cfg, 0.37)
    seat = chair(np.random.default_rng(6), cfg, 0.5)
    assert len(legs.shapes.circles) == 4 and not seat.shapes.circles and len(seat.shapes.segments) == 4
    # every height draws the same numbers from the area stream: same areas whatever the height
    r1 = Recording(_with(SimConfig(), sensor__mount_height=0.2), "train", 4, 0)
    r2 = Recording(SimConfig(), "train", 4, 0)
    assert r1.world.layout.spaces == r2.world.layout.spaces
    assert r1.streams.area.bit_generator.state == r2.streams.area.bit_generator.state


def test_population_variants_appear():
    cfg = _with(VARIED, variety__objects=json.loads(ALL.model_dump_json()))
    names = set()
    for k in range(4):
        names |= set(Recording(cfg, "train", 7, k).agents.variant)
    tags = {t for n in names for t in n.split("+")}
    assert {"person:blob", "person:legs", "three_wheel", "basket", "attendant", "transit", "leg_rest",
            "resized", "legs_together", "long_coat"} <= tags


def test_hard_negatives_are_added_after_todays_clutter():
    cfg = _with(SimConfig(), variety__clutter={"door_frame_p": 1.0, "poles_per_100m2": 5.0})
    a, b = Recording(SimConfig(), "val", 1, 0).world, Recording(cfg, "val", 1, 0).world
    assert np.array_equal(b.circles[: len(a.circles)], a.circles)
    assert np.array_equal(b.segments[: len(a.segments)], a.segments)
    assert len(b.circles) > len(a.circles)  # poles
    assert len(b.segments) >= len(a.segments) + 8 * len(a.layout.doors) - 1  # two jambs per door


def test_drow_writer_refuses_other_geometry(tmp_path, capsys):
    from evaluation.sim.cli import main

    p = tmp_path / "varied.yaml"
    p.write_text((REPO / "config" / "sim_varied.yaml").read_text())
    assert main(["--out", str(tmp_path), "--split", "test", "--scans", "5", "--seed", "0",
                 "--config", str(p), "--quiet"]) == 2
    assert "variety.sensor.increment_deg" in capsys.readouterr().err
    q = tmp_path / "mir.yaml"
    q.write_text("sensor: {n_beams: 541, angle_min_deg: 135.0, angle_increment_deg: -0.5}\n")
    assert main(["--out", str(tmp_path), "--split", "test", "--scans", "5", "--seed", "0",
                 "--config", str(q), "--quiet"]) == 2
    assert "sensor.n_beams" in capsys.readouterr().err


def test_varied_profile_writes_mcap(tmp_path):
    from drow_detect.data.mcap_io import McapLog
    from evaluation.sim.cli import main

    text = (REPO / "config" / "sim_varied.yaml").read_text().replace(
        "scans_per_recording: 1000", "scans_per_recording: 8")
    p = tmp_path / "varied.yaml"
    p.write_text(text)
    assert main(["--out", str(tmp_path), "--split", "train", "--scans", "24", "--seed", "0",
                 "--config", str(p), "--format", "mcap", "--quiet"]) == 0
    beams = set()
    for k in range(3):
        scans = list(McapLog(tmp_path / "train" / f"sim-train-0-{k}.mcap").scans("/scan"))
        assert len(scans) == 8
        beams.add(scans[0].n_beams)
    assert len(beams) == 3

"""fusion.static_structure and the pipeline's use of it: detections on structure that stayed put
start no tracks. Scenes are ray-cast by tests/fusion/scene.py (posts and legs in a round room)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drow_detect.detection import Detection
from drow_detect.detector import Detector
from drow_detect.poses import Pose, compose, relative, transform_points
from drow_detect.scan import Scan
from fusion.config import FusionConfig, LaserConfig, OdometryConfig, StaticStructureConfig
from fusion.pipeline import Pipeline
from fusion.static_structure import StaticStructure
from tests.fusion.scene import legs, render

PERIOD = 0.08
POST = (3.0, 1.0)  # a furniture leg (a circle of the scene's leg radius) in odom
CFG = StaticStructureConfig(enabled=True)


def walker(t: float) -> tuple[float, float]:
    """A person crossing the room along y at 0.8 m/s."""
    return (4.5, -3.0 + 0.8 * t)


def moving_laser(t: float) -> Pose:
    """A laser driving along x at 0.4 m/s, turning slowly."""
    return (-2.0 + 0.4 * t, 0.1 * math.sin(0.5 * t), 0.15 * t)


def _scene(t: float, laser: Pose, people=(walker,), posts=(POST,), seq: int = 0):
    circles = list(posts) + [c for p in people for c in legs(p(t))]
    return render(laser, circles, t, "laser", seq)


def _in_laser(laser: Pose, xy) -> np.ndarray:
    return transform_points(relative(laser, (0.0, 0.0, 0.0)), np.asarray(xy, float).reshape(-1, 2))


def _feed(structure, until, laser=moving_laser, **scene):
    for k in range(int(until / PERIOD)):
        t = k * PERIOD
        structure.add("/scan", _scene(t, laser(t), seq=k, **scene), laser(t))


def test_a_post_seen_from_a_moving_laser_is_static_and_a_walking_person_is_not():
    s = StaticStructure(CFG)
    _feed(s, 6.0)
    t = 6.0
    laser = moving_laser(t)
    scan = _scene(t, laser)
    v = s.judge("/scan", scan, laser, _in_laser(laser, [POST, walker(t)]))
    assert v.static.tolist() == [True, False]
    assert v.share[0] > 0.95 and v.share[1] < 0.3
    assert v.views[0] >= CFG.min_views
    # the same history judged with the laser's pose wrong by 0.5 m: the post's returns no
    # longer lie where the views had theirs, so the frames are what made it static
    off = (laser[0] + 0.5, laser[1], laser[2])
    assert not s.judge("/scan", scan, off, _in_laser(laser, [POST])).static[0]


@settings(max_examples=8, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))
def test_the_verdict_does_not_depend_on_where_odom_is(tx, ty, yaw):
    """The same scans with every laser pose moved by one rigid transform (another odom
    origin) give the same shares: only the poses relative to each other matter."""
    moved = (tx, ty, yaw)
    a, b = StaticStructure(CFG), StaticStructure(CFG)
    scans = [(k * PERIOD, _scene(k * PERIOD, moving_laser(k * PERIOD), seq=k)) for k in range(60)]
    for t, scan in scans[:-1]:
        a.add("/scan", scan, moving_laser(t))
        b.add("/scan", scan, compose(moved, moving_laser(t)))
    t, scan = scans[-1]
    dets = _in_laser(moving_laser(t), [POST, walker(t)])
    va = a.judge("/scan", scan, moving_laser(t), dets)
    vb = b.judge("/scan", scan, compose(moved, moving_laser(t)), dets)
    assert va.static.tolist() == vb.static.tolist() == [True, False]
    np.testing.assert_allclose(va.share, vb.share, atol=1e-9)
    assert va.views.tolist() == vb.views.tolist()


def test_views_that_could_not_see_the_spot_do_not_count_against_it():
    """A person passing between the laser and the post hides it in a third of the views."""
    def passer(t):  # walks back and forth across the line of sight to the post, 1.5 m out
        return (1.5 * math.cos(math.atan2(*POST[::-1])), 0.5 + 1.2 * math.sin(2.0 * t))
    s = StaticStructure(CFG)
    origin = (0.0, 0.0, 0.0)
    _feed(s, 6.0, laser=lambda t: origin, people=(passer,))
    scan = _scene(6.0, origin, people=())
    v = s.judge("/scan", scan, origin, np.array([POST]))
    hidden = StaticStructure(CFG.model_copy(update={"occlusion_margin_m": 1e3}))
    _feed(hidden, 6.0, laser=lambda t: origin, people=(passer,))
    u = hidden.judge("/scan", scan, origin, np.array([POST]))
    assert v.static[0] and v.share[0] > 0.95
    assert u.share[0] < v.share[0] - 0.1  # counting the hidden views as free lowers the share


def _no_return_where(scan: Scan, laser: Pose, hide) -> Scan:
    """`scan` with the beams whose return lies where `hide(odom points)` says read as none."""
    pts = transform_points(laser, scan.points(only_valid=False))
    with np.errstate(invalid="ignore"):
        gone = hide(pts)
    return scan.replace(ranges=np.where(gone, np.nan, scan.ranges))


def test_a_dark_post_that_returns_in_half_the_views_is_static_unless_no_return_is_free():
    """A dark furniture leg gives no return in every other scan (the real empty room: a fifth
    to a quarter of all beams). Read as free space those views halve its share; read as no
    evidence, it is what it is: always there when seen."""
    near_post = lambda pts: np.hypot(*(pts - np.array(POST)).T) < 0.2  # noqa: E731
    shares = {}
    for free in (True, False):
        s = StaticStructure(CFG.model_copy(update={"no_return_sees_through": free}))
        for k in range(int(6.0 / PERIOD)):
            t = k * PERIOD
            scan = _scene(t, moving_laser(t), seq=k)
            if (k // 4) % 2:  # a view every 4th scan (view_step_s 0.25): every other view dark
                scan = _no_return_where(scan, moving_laser(t), near_post)
            s.add("/scan", scan, moving_laser(t))
        laser = moving_laser(6.0)
        v = s.judge("/scan", _scene(6.0, laser), laser, _in_laser(laser, [POST, walker(6.0)]))
        shares[free] = v.share[0]
        assert not v.static[1]  # the walking person, either way
        assert v.static[0] == (not free)
    assert shares[True] < 0.6 and shares[False] > 0.95


def test_a_person_walking_in_open_space_is_not_static_when_no_return_says_nothing():
    """Nothing within range behind where the walker goes (beyond 5 m to the laser's left,
    everything reads no return; the wall to its right stays, so the scans are views). Read as
    free space, the views of the walker's place see it empty; read as no evidence, too few views
    judge it. Static neither way."""
    origin = (0.0, 0.0, 0.0)
    far = lambda pts: (np.hypot(*pts.T) > 5.0) & (pts[:, 1] > 0)  # noqa: E731  (laser at origin)
    verdicts = {}
    for free in (True, False):
        s = StaticStructure(CFG.model_copy(update={"no_return_sees_through": free}))
        for k in range(int(6.0 / PERIOD)):
            t = k * PERIOD
            s.add("/scan", _no_return_where(_scene(t, origin, posts=(), seq=k), origin, far),
                  origin)
        scan = _no_return_where(_scene(6.0, origin, posts=()), origin, far)
        assert np.hypot(*walker(6.0)) < 5.0 and walker(6.0)[1] > 0  # its returns are there
        verdicts[free] = s.judge("/scan", scan, origin, _in_laser(origin, [walker(6.0)]))
    assert verdicts[True].views[0] >= CFG.min_views and verdicts[True].share[0] < 0.3
    assert verdicts[False].views[0] < CFG.min_views
    assert not verdicts[True].static[0] and not verdicts[False].static[0]


def test_a_person_standing_still_is_static_only_after_min_span():
    """Standing from t = 0 (every view occupied): at 2.9 s the views span less than 3 s."""
    def stander(t):
        return (2.0, -1.0)
    origin = (0.0, 0.0, 0.0)
    verdicts = {}
    for span in (CFG.min_span_s, 0.0):
        s = StaticStructure(CFG.model_copy(update={"min_span_s": span}))
        _feed(s, 2.9, laser=lambda t: origin, people=(stander,), posts=())
        v = s.judge("/scan", _scene(2.9, origin, people=(stander,), posts=()), origin,
                    np.array([stander(2.9)]))
        assert v.share[0] == 1.0 and v.views[0] >= CFG.min_views
        verdicts[span] = bool(v.static[0])
    assert verdicts == {CFG.min_span_s: False, 0.0: True}


def test_a_person_who_walked_in_and_stopped_becomes_static_later():
    def stopper(t):  # walks in, stands still from t = 1 s
        return (2.0, -1.0 + 0.8 * min(t, 1.0))
    origin = (0.0, 0.0, 0.0)
    for until, expected in ((3.0, False), (9.5, True)):
        s = StaticStructure(CFG)
        _feed(s, until, laser=lambda t: origin, people=(stopper,), posts=())
        scan = _scene(until, origin, people=(stopper,), posts=())
        assert s.judge("/scan", scan, origin, np.array([stopper(until)])).static[0] == expected


def test_a_laser_with_a_negative_increment_judges_the_same():
    """The MiR's scanners sweep right to left (increment -0.5 deg): the same scene, beams reversed."""
    def flipped(scan):
        return Scan(scan.ranges[::-1].copy(), scan.angle_max, -scan.angle_increment,
                    scan.range_min, scan.range_max, stamp=scan.stamp, frame_id=scan.frame_id)
    a, b = StaticStructure(CFG), StaticStructure(CFG)
    for k in range(75):
        t = k * PERIOD
        scan = _scene(t, moving_laser(t), seq=k)
        a.add("/scan", scan, moving_laser(t))
        b.add("/scan", flipped(scan), moving_laser(t))
    t = 75 * PERIOD
    scan, dets = _scene(t, moving_laser(t)), _in_laser(moving_laser(t), [POST, walker(t)])
    va = a.judge("/scan", scan, moving_laser(t), dets)
    vb = b.judge("/scan", flipped(scan), moving_laser(t), dets)
    assert va.static.tolist() == vb.static.tolist() == [True, False]
    np.testing.assert_allclose(vb.share, va.share, atol=1e-9)


def test_blind_beams_and_blank_scans_see_nothing():
    """Beams masked as the robot's own body never count as having seen a place, and a scan
    with (almost) no returns is no view; otherwise both would call the post's place free."""
    origin = (0.0, 0.0, 0.0)
    scan0 = _scene(0.0, origin)
    post_beams = np.abs(scan0.angles - math.atan2(POST[1], POST[0])) < math.radians(5)
    s = StaticStructure(CFG)
    for k in range(int(6.0 / PERIOD)):
        t = k * PERIOD
        if k % 2:  # every other view: blind where the post is, and the post not there
            s.add("/scan", _scene(t, origin, posts=(), seq=k), origin, blind=post_beams)
        else:
            s.add("/scan", _scene(t, origin, seq=k), origin)
    v = s.judge("/scan", _scene(6.0, origin), origin, np.array([POST]))
    assert v.static[0] and v.share[0] > 0.95
    blank = Scan(np.full(scan0.n_beams, np.nan), scan0.angle_min, scan0.angle_increment,
                 scan0.range_min, scan0.range_max, stamp=7.0)
    assert not s.add("/scan", blank, origin)


def test_settings_that_can_never_be_static_are_refused():
    with pytest.raises(ValueError, match="min_span_s"):
        StaticStructureConfig(min_span_s=9.0, window_s=8.0)
    with pytest.raises(ValueError, match="min_views"):
        StaticStructureConfig(min_views=40, window_s=8.0, view_step_s=0.25)


def test_views_age_out_and_come_at_most_every_view_step():
    s = StaticStructure(CFG)
    origin = (0.0, 0.0, 0.0)
    assert s.add("/scan", _scene(0.0, origin), origin)
    assert not s.add("/scan", _scene(0.1, origin), origin)  # within view_step_s
    _feed(s, 6.0, laser=lambda t: origin)
    for k in range(int(20.0 / PERIOD)):  # 20 s: the views kept are bounded by the window
        s.add("/scan", _scene(6.0 + k * PERIOD, origin), origin)
    held = len(s._views["/scan"])
    assert held <= CFG.window_s / CFG.view_step_s + 1
    late = 26.0 + CFG.window_s + 1.0  # past the window: nothing left to judge by
    v = s.judge("/scan", _scene(late, origin), origin, np.array([POST]))
    assert v.views[0] == 0 and not v.static[0] and math.isnan(v.share[0])
    v = s.judge("/other", _scene(6.0, origin), origin, np.array([POST]))  # another laser's
    assert v.views[0] == 0


def test_a_detection_without_returns_around_it_is_not_judged():
    s = StaticStructure(CFG)
    origin = (0.0, 0.0, 0.0)
    _feed(s, 6.0, laser=lambda t: origin)
    v = s.judge("/scan", _scene(6.0, origin), origin, np.array([[1.0, -1.0]]))  # free space
    assert not v.static[0] and v.views[0] == 0


@pytest.fixture(scope="module")
def detector():
    return Detector.load(None)  # only for the pipeline's construction: detections are given


def _pipe(detector, enabled=True):
    cfg = FusionConfig(lasers=(LaserConfig(topic="/scan", mount=(0.0, 0.0, 0.0)),),
                       odometry=OdometryConfig(source="stationary"),
                       static_structure=CFG.model_copy(update={"enabled": enabled}))
    return Pipeline(cfg, detector=detector)


def _person_det(xy) -> Detection:
    return Detection(float(xy[0]), float(xy[1]), 0.9, "person", {"person": 0.9})


def test_pipeline_starts_no_track_on_structure_but_keeps_a_standing_persons_track(detector):
    """A ghost on the post from t = 4 s (in view since 0) starts no track; a person standing
    still since t = 0 (tracked from the start) keeps their track; a walker gets one."""
    def stander(t):
        return (1.5, -1.5)
    origin = (0.0, 0.0, 0.0)
    runs = {}
    for enabled in (True, False):
        pipe = _pipe(detector, enabled)
        out = []
        for k in range(int(8.0 / PERIOD)):
            t = k * PERIOD
            scan = _scene(t, origin, people=(walker, stander), seq=k)
            dets = [_person_det(walker(t)), _person_det(stander(t))]
            if t >= 4.0:
                dets.append(_person_det(POST))
            out += pipe.scan("/scan", scan, dets)
        runs[enabled] = (out + pipe.flush(), pipe.counters)
    for enabled, (out, counters) in runs.items():
        last = out[-1]
        near = {name: min((np.hypot(*(tr.position - np.array(p))) for tr in last.tracks),
                          default=np.inf)
                for name, p in (("walker", walker(last.scan.stamp)), ("stander", (1.5, -1.5)),
                                ("post", POST))}
        assert near["walker"] < 0.3 and near["stander"] < 0.3
        withheld = np.array([(d.x, d.y) for r in out for d in r.withheld]).reshape(-1, 2)
        if enabled:
            assert near["post"] > 1.0  # no ghost
            assert len(withheld) and np.allclose(withheld, POST)  # only the ghost's, in odom
            assert counters["static_withheld"] == len(withheld) > 0
        else:
            assert near["post"] < 0.3 and not len(withheld)
            assert counters["static_withheld"] == 0


def test_the_shipped_fusion_yaml_is_the_code_defaults_with_the_test_on():
    from fusion.config import default_fusion_config_path, load_fusion_config

    shipped = load_fusion_config(default_fusion_config_path())
    assert shipped == FusionConfig() and shipped.static_structure.enabled


def test_pipeline_views_go_with_a_reset_and_low_scores_are_not_judged(detector):
    """An odometry jump (reset) forgets the views; a ghost scored under the tracker's floor
    is not judged (the tracker ignores it anyway), so it is never counted as withheld."""
    origin = (0.0, 0.0, 0.0)
    pipe = _pipe(detector)
    low = Detection(POST[0], POST[1], 0.1, "person", {"person": 0.1})
    for k in range(int(6.0 / PERIOD)):
        pipe.scan("/scan", _scene(k * PERIOD, origin, people=(), seq=k), [low])
    pipe.flush()
    assert pipe.static._views["/scan"] and pipe.counters["static_withheld"] == 0
    pipe.reset()
    assert not pipe.static._views

"""lifecycle.confirm_detection_score: a hit by a detection the detector is sure of confirms the
track at once (its birth included); weaker hits confirm by the LLR score as before."""

from drow_track.config import LifecycleConfig, TrackerConfig
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import steady

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}


def _scores_until_confirmed(cfg: TrackerConfig, scores: list[float]) -> int | None:
    """The scan at which the track of one detection per scan at the same spot is confirmed."""
    trk = Tracker(cfg)
    for k, s in enumerate(scores):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, s, dict(PROBS))])
        if any(t.status == TrackStatus.CONFIRMED for t in tracks):
            return k
    return None


def _with(threshold: float | None) -> TrackerConfig:
    return TrackerConfig(lifecycle=LifecycleConfig(confirm_detection_score=threshold,
                                                   warmup_s=None))


def test_off_by_default_and_then_the_llr_confirms_on_the_third_hit():
    assert TrackerConfig().lifecycle.confirm_detection_score is None  # config/tracker.yaml
    assert _scores_until_confirmed(steady(), [0.99] * 6) == 2  # past the start-up warm-up


def test_a_sure_birth_is_confirmed_at_once_a_less_sure_one_is_not():
    assert _scores_until_confirmed(_with(0.9), [0.95] * 6) == 0
    assert _scores_until_confirmed(_with(0.9), [0.9] * 6) == 0  # at the threshold: sure
    assert _scores_until_confirmed(_with(0.9), [0.85] * 6) == 2  # below it: the LLR's third hit


def test_a_sure_later_hit_confirms_a_tentative_track():
    assert _scores_until_confirmed(_with(0.9), [0.5, 0.95, 0.5, 0.5]) == 1


def test_a_confirmed_sure_track_gets_a_public_id_and_coasts():
    trk = Tracker(_with(0.9))
    (t,) = trk.step(0.0, [Detection(2.0, 0.0, 0.97, dict(PROBS))])
    assert t.status == TrackStatus.CONFIRMED and t.id > 0
    (t2,) = trk.step(0.077, [])
    assert t2.id == t.id and t2.status == TrackStatus.COASTING


def test_a_sure_detection_beside_a_track_does_not_confirm_a_second_track_at_once():
    """Inside a confirmed track's gate a sure detection is the track's object or a new one:
    its alternative birth must earn confirmation, or one person could get two ids at once."""
    trk = Tracker(_with(0.9))
    for k in range(5):
        trk.step(k * 0.077, [Detection(2.0, 0.0, 0.97, dict(PROBS))])
    for k in (5, 6):  # its birth, then its tentative track's next sure hit: neither confirms
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, 0.97, dict(PROBS)),
                                      Detection(2.3, 0.0, 0.97, dict(PROBS))])
        assert len([t for t in tracks if t.status != TrackStatus.TENTATIVE]) == 1

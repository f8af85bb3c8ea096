"""Tracker configurations the tests share."""

from drow_track.config import TrackerConfig


def steady(cfg: TrackerConfig | None = None) -> TrackerConfig:
    """`cfg` (default: the defaults) without the start-up warm-up (`lifecycle.warmup_s`): the
    steady-state rules a test is about. Its detections carry no score (1.0), clutter too, which
    the warm-up would confirm at once."""
    cfg = cfg or TrackerConfig()
    return cfg.model_copy(update={"lifecycle": cfg.lifecycle.model_copy(update={"warmup_s": None})})


STEADY = steady()

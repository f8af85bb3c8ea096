"""Objects that exist but are not labelled ("don't care"), and objects by kind, for scoring.

Simulated logs list, beside each scan's labelled objects, the objects in view with fewer returns
than labelling needs (`GtFrame.unlabelled`: occluded, far). A detection or track on one is
neither right nor wrong: `without_dont_care` drops what such an object takes, by the score
order the protocol matches in: a detection that grows the labelled objects' matching (in
decreasing score, `matching.prefix_gains`) is theirs at every threshold; of the others (false
positives at every threshold), each don't-care object takes the nearest within the radius (an
object is never a miss). Tracks in MOT, which carry no score order, go by
`evaluation.mot.absorbed` instead. Scoring with them as normal objects is the "strict" view;
both are reported.

`object_kinds` sorts each scan's labelled objects into the kinds a tracker should help with
differently, from the scan sequence of their identities:

- ``just_born``: first labelled less than `born_s` ago (a track needs scans to confirm);
- ``after_gap``: labelled again less than `gap_s` after a stretch of scans where it was not
  (an occlusion it may have coasted through), not just born;
- ``sparse``: fewer than `sparse_returns` returns on it (where the source counts returns);
- ``standing``: moving slower than `standing_mps` on the scan (a parked wheelchair, a person
  who stopped: what a filter of static structure could cost);
- ``other``: the rest (moving, visible, known for a while).

Scored by kind, a scan's objects of the other kinds are don't care, so each kind's AP counts
only what is found or missed of that kind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drow_detect.data.ground_truth import GtFrame, GtObject
from evaluation.frames import DetArrays
from evaluation.matching import distances, prefix_gains, within
from evaluation.mot import absorbed

KINDS = ("just_born", "after_gap", "sparse", "standing", "other")


def without_dont_care(dets: DetArrays, labelled: Sequence[GtObject],
                      dont_care: Sequence[GtObject], radius: float) -> DetArrays:
    """`dets` less those the `dont_care` objects take (as many as can be, one each, the nearest,
    within `radius`; laser frame): only detections that add no match to `labelled` at any
    threshold of their `score` at this `radius` (module docstring), so a strong detection
    between a labelled object and a don't-care one stays the labelled object's, whatever a
    weaker one could have matched. Among tied scores, the detections a don't-care object could
    take are offered to the labelled objects last (the same count of matches either way, and
    the result does not hang on the input order). What the region and the class filters drop
    later (`EvalFrames.build`) is not known here, as with any radius other than `radius`."""
    if not dont_care or not len(dets.score):
        return dets
    xy = lambda objs: np.array([[o.x, o.y] for o in objs], dtype=np.float64).reshape(-1, 2)
    ign = xy(dont_care)
    near_ign = within(distances(dets.xy, ign), radius).any(axis=1)
    order = np.lexsort((near_ign, -dets.score))
    lab = xy(labelled)
    grows = (prefix_gains(within(distances(dets.xy[order], lab), radius)).astype(bool)
             if len(lab) else np.zeros(len(order), dtype=bool))
    free = order[~grows]
    if not len(free):
        return dets
    # the free ones that the don't-care objects take: most of them, then the least distance
    gone = free[absorbed(dets.xy[free], np.zeros((0, 2)), ign, radius)]
    if not len(gone):
        return dets
    keep = np.ones(len(dets.score), dtype=bool)
    keep[gone] = False
    return dets.keep(keep)


def object_kinds(frames: Sequence[tuple[float, GtFrame | None]], born_s: float = 1.0,
                 gap_s: float = 1.0, sparse_returns: int = 10, max_step_s: float = 0.25,
                 standing_mps: float = 0.1) -> list[dict[int, str]]:
    """Per scan (one laser's scans in stamp order: (stamp, ground truth or None)), the kind of
    each labelled object id (module docstring). An object is "not labelled" on a scan where it
    is missing from the labelled list; a step over `max_step_s` between consecutive scans (a
    gap in the recording) restarts every object's history."""
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    back: dict[int, float] = {}  # when it was labelled again after a gap
    prev_stamp = None
    out: list[dict[int, str]] = []
    for stamp, gt in frames:
        if prev_stamp is not None and stamp - prev_stamp > max_step_s:
            first.clear(), last.clear(), back.clear()
        kinds: dict[int, str] = {}
        for o in (gt.objects if gt is not None else ()):
            if o.id not in first:
                first[o.id] = stamp
            elif prev_stamp is not None and last.get(o.id) != prev_stamp:
                back[o.id] = stamp
            last[o.id] = stamp
            if stamp - first[o.id] < born_s:
                kinds[o.id] = "just_born"
            elif o.id in back and stamp - back[o.id] < gap_s:
                kinds[o.id] = "after_gap"
            elif o.returns is not None and o.returns < sparse_returns:
                kinds[o.id] = "sparse"
            elif math.hypot(o.vx, o.vy) < standing_mps:
                kinds[o.id] = "standing"
            else:
                kinds[o.id] = "other"
        out.append(kinds)
        prev_stamp = stamp
    return out

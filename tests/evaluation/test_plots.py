"""pr_curves.png: the peak-F1 and EER markers stay visible (legends below the axes), and a curve
without a true positive gets no markers."""

from __future__ import annotations

import numpy as np
import pytest

from tests.evaluation.eval_builders import HAND_FRAMES, annotations, dets
from drow_detect.data.ground_truth import CLASSES
from evaluation import plots
from evaluation.frames import EvalFrames
from evaluation.pr import equal_error_rate
from evaluation.report import evaluate


@pytest.fixture
def figures(monkeypatch):
    kept = []
    real_close = plots.plt.close
    monkeypatch.setattr(plots.plt, "close", lambda fig: kept.append(fig))
    yield kept
    for fig in kept:
        real_close(fig)


def test_pr_curve_legends_do_not_cover_the_markers(tmp_path, figures):
    # the hand frames plus a frame whose top-scoring detection is a false positive
    extra = ("fp", annotations(9, {"person": [(1.0, 0.0)]}),
             dets((5.0, 5.0, 0.95, "person"), (1.0, 0.0, 0.5, "person")))
    result = evaluate(EvalFrames.build(CLASSES, [*HAND_FRAMES, extra]))
    path = plots.plot_pr_curves(result, tmp_path / "pr_curves.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = figures
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes = [ax for ax in fig.axes if ax.get_legend() is not None]
    assert axes
    for ax in axes:
        legend, frame = ax.get_legend().get_window_extent(renderer), ax.get_window_extent(renderer)
        assert legend.y1 <= frame.y0  # wholly below the axes: it hides no marker
        name = ax.get_title().split(" (")[0]
        c = result.curves[name][result.headline_radius]
        eer, e = equal_error_rate(c)
        marks = {ln.get_label(): ln for ln in ax.lines if ln.get_marker() == "s"}
        if e is None:  # walker: one point, no true positive
            assert not marks and not [ln for ln in ax.lines if ln.get_marker() == "o"]
            continue
        (label, line), = marks.items()
        assert label.startswith(f"EER {eer:.3f}")
        assert (line.get_xdata()[0], line.get_ydata()[0]) == (c.recall[e], c.precision[e])
    # the person panel: P = R = 0 first (the false positive), then P = 1/2, R = 1: EER 3/4
    person = result.curves["person"][result.headline_radius]
    np.testing.assert_allclose(person.precision, [0, 1 / 2])
    np.testing.assert_allclose(person.recall, [0, 1])
    assert equal_error_rate(person) == (pytest.approx(0.75), 1)

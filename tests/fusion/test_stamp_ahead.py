"""fusion.stamp_ahead.StampAhead: a scan stamped far ahead waits for its laser's next one."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fusion.stamp_ahead import AHEAD_S, StampAhead


def test_steady_stamps_go_on_at_once_and_the_first_of_a_source_always_does():
    g = StampAhead()
    assert g.offer("/a", 1e6, "a0") == (["a0"], None)  # nothing to compare the first with
    assert g.offer("/b", 5.0, "b0") == (["b0"], None)  # each laser has its own stamps
    assert g.offer("/a", 1e6 + 0.1, "a1") == (["a1"], None)
    assert g.offer("/b", 5.0 + AHEAD_S, "b1") == (["b1"], None)  # exactly AHEAD_S still goes
    assert g.n_held == 0


def test_a_gap_in_the_data_holds_its_first_scan_until_the_next_one_goes_on_from_there():
    g = StampAhead()
    g.offer("/a", 10.0, "a0")
    assert g.offer("/a", 27.0, "after gap") == ([], None) and g.n_held == 1
    assert g.offer("/a", 27.08, "next") == (["after gap", "next"], None)
    assert g.offer("/a", 27.16, "then") == (["then"], None)  # the laser's stamps are 27 s on


def test_a_wrong_stamp_far_ahead_is_refused_by_the_next_scan_and_names_the_stamps():
    g = StampAhead()
    g.offer("/a", 10.0, "a0")
    g.offer("/b", 10.04, "b0")
    assert g.offer("/a", 1e6, "bogus") == ([], None)
    assert g.offer("/b", 10.12, "b1") == (["b1"], None)  # another laser's scan decides nothing
    out, refused = g.offer("/a", 10.08, "a1")
    assert out == ["a1"] and refused is not None
    assert (refused.item, refused.stamp, refused.newest, refused.next_stamp) == (
        "bogus", 1e6, 10.0, 10.08)
    assert g.offer("/a", 10.16, "a2") == (["a2"], None)  # the old line goes on


def test_two_gaps_in_a_row_lose_nothing_the_second_is_held_in_turn():
    g = StampAhead()
    g.offer("/a", 0.0, "a0")
    g.offer("/a", 100.0, "first")
    out, refused = g.offer("/a", 200.0, "second")
    assert out == ["first"] and refused is None and g.n_held == 1
    assert g.offer("/a", 200.1, "third") == (["second", "third"], None)


def test_a_laser_slower_than_one_scan_per_ahead_s_loses_nothing_each_scan_one_late():
    g = StampAhead()
    period = 1.2 * AHEAD_S
    got = [g.offer("/slow", k * period, k) for k in range(20)]
    assert all(r is None for _, r in got)
    assert [out for out, _ in got] == [[0], []] + [[k - 1] for k in range(2, 20)]
    assert [item for _, item in g.release()] == [19]


def test_the_held_scan_is_refused_only_when_the_next_comes_back_past_ahead_s():
    for next_stamp, refused in ((50.0 - AHEAD_S - 0.01, True), (50.0 - AHEAD_S + 0.01, False),
                                (10.1, True), (80.0, False)):
        g = StampAhead()
        g.offer("/a", 10.0, "a0")
        g.offer("/a", 50.0, "held")
        out, r = g.offer("/a", next_stamp, "next")
        assert (r is not None) == refused, next_stamp
        assert ("held" in out) != refused


def test_release_gives_the_held_scans_in_stamp_order_and_restart_forgets_the_newest():
    g = StampAhead()
    for src, t in (("/a", 0.0), ("/b", 0.0), ("/a", 50.0), ("/b", 30.0)):
        g.offer(src, t, f"{src}{t}")
    assert g.release() == [("/b", "/b30.0"), ("/a", "/a50.0")] and g.n_held == 0
    assert g.offer("/a", 50.05, "x") == (["x"], None)  # released: its stamp is the newest
    g.restart()
    assert g.offer("/a", 1e9, "y") == (["y"], None)  # after a restart a first scan again


def test_a_non_positive_window_is_refused():
    with pytest.raises(ValueError, match="ahead_s"):
        StampAhead(0.0)


@given(st.lists(st.tuples(st.sampled_from("ab"),
                          st.one_of(st.floats(0.0, 0.2), st.floats(-3.0, 3.0),
                                    st.floats(1.5, 1e6))), max_size=40))
def test_nothing_is_lost_and_steady_stamps_are_never_held(steps):
    """Every item offered is let on, refused or still held, exactly once; an item whose stamp
    is within AHEAD_S past its source's newest goes on at once."""
    g = StampAhead()
    last = {"a": 0.0, "b": 0.0}
    newest: dict[str, float] = {}
    stamps: dict[int, float] = {}
    seen, refused = [], []
    for i, (src, step) in enumerate(steps):
        stamp = last[src] = last[src] + step
        stamps[i] = stamp
        before = newest.get(src, -math.inf)
        out, r = g.offer(src, stamp, i)
        seen += out
        refused += [r.item] if r else []
        if stamp <= before + AHEAD_S:
            assert out and out[-1] == i
        newest[src] = max([before] + [stamps[j] for j in out])  # what went on sets the newest
    kept = [item for _, item in g.release()]
    assert sorted(seen + refused + kept) == list(range(len(steps)))

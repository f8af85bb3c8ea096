"""fusion.settled: a laser's frame and geometry, relearnt after RELEARN_AFTER agreeing scans."""

import pytest

from fusion.settled import Settled


def test_the_first_value_rules_until_enough_scans_in_a_row_agree_on_another():
    s = Settled(relearn_after=3)
    assert s.check("/a", "odd").ok  # the first scan sets the rule
    for _ in range(2):
        v = s.check("/a", "laser")
        assert not v.ok and v.settled == "odd" and v.relearned is None
    v = s.check("/a", "laser")  # the third in a row
    assert v.ok and v.settled == "laser" and v.relearned == "odd"
    assert not s.check("/a", "odd").ok and s.get("/a") == "laser"
    assert s.check("/b", "other").ok  # each laser its own rule
    assert dict(s.items()) == {"/a": "laser", "/b": "other"}


def test_a_streak_must_be_unbroken_and_of_one_value():
    s = Settled(relearn_after=3)
    s.check("/a", "x")
    for v in ("y", "y", "x", "y", "y", "z", "z"):  # broken by x, then by z
        s.check("/a", v)
    assert s.get("/a") == "x"
    assert s.check("/a", "z").ok and s.get("/a") == "z"  # z, z, z


def test_refuses_a_streak_below_one():
    with pytest.raises(ValueError, match="relearn_after"):
        Settled(relearn_after=0)


def test_adopt_sets_the_rule_at_once_and_ends_a_streak():
    s = Settled(relearn_after=3)
    assert s.adopt("/a", "x") is None  # no rule before
    s.check("/a", "y")
    s.check("/a", "y")  # a streak of two
    assert s.adopt("/a", "x") is None  # the same rule: nothing replaced
    assert not s.check("/a", "y").ok  # the streak started again: one y
    assert s.adopt("/a", "z") == "x" and s.get("/a") == "z"
    assert s.check("/a", "z").ok and not s.check("/a", "x").ok

"""Each property is written once and registered twice (issue 12): a fast test in the default run
(a few dozen examples, derandomized by the "fast" profile of tests/conftest.py) and a
`@pytest.mark.slow` twin with 10,000 fresh examples (``pytest -m slow tests/property``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

SLOW_EXAMPLES = 10_000


def fast_and_slow(*strategies: st.SearchStrategy, fast: int = 40,
                  **kw_strategies: st.SearchStrategy) -> Callable[[Callable[..., Any]], tuple]:
    """Decorator: ``test_x, test_x_slow = fast_and_slow(st.integers())(check_x)``."""

    def register(prop: Callable[..., Any]) -> tuple:
        fast_test = settings(max_examples=fast)(given(*strategies, **kw_strategies)(prop))
        slow_test = pytest.mark.slow(settings(max_examples=SLOW_EXAMPLES, derandomize=False)(
            given(*strategies, **kw_strategies)(prop)))
        return fast_test, slow_test

    return register

"""Shared test fixtures: paths to the shared real data (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"
REALDATA = SHARED / "realdata"


@pytest.fixture(scope="session")
def realdata() -> Path:
    if not REALDATA.is_dir():
        pytest.skip(f"real recordings not found at {REALDATA} (clone beside ../shared/ to run)")
    return REALDATA


# -- hypothesis profiles (tests/property, issue 12) ------------------------------------------
# "fast" (the default) is derandomized, so a CI run tests the same examples every time; the
# property tests set their own max_examples (a few dozen by default, 10,000 in their
# `@pytest.mark.slow` twins). HYPOTHESIS_PROFILE=explore draws new examples on every run.
import os as _os  # noqa: E402

from hypothesis import HealthCheck as _HealthCheck  # noqa: E402
from hypothesis import settings as _settings  # noqa: E402

_settings.register_profile(
    "fast", derandomize=True, deadline=None, database=None, print_blob=True,
    suppress_health_check=[_HealthCheck.too_slow, _HealthCheck.data_too_large])
_settings.register_profile(
    "explore", derandomize=False, deadline=None, print_blob=True,
    suppress_health_check=[_HealthCheck.too_slow, _HealthCheck.data_too_large])
_settings.load_profile(_os.environ.get("HYPOTHESIS_PROFILE", "fast"))

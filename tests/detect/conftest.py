"""Fixtures of the detector tests."""

from __future__ import annotations

import pytest

from drow_detect.network import DrowNet
from tests.detect.helpers import random_net


@pytest.fixture
def net3() -> DrowNet:
    return random_net(3)

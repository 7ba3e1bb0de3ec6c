"""Fixtures of the graph tests (real nodes, real rclpy and Fast DDS): ``probe``."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from probe import Probe


@pytest.fixture
def probe() -> Iterator[Probe]:
    """A Probe, closed at teardown."""
    p = Probe()
    yield p
    p.close()

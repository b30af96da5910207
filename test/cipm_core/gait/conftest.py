"""Fixtures of the gait tests."""

from __future__ import annotations

import pytest
from gait_walks import PAPER_CASES


@pytest.fixture(params=sorted(PAPER_CASES))
def case(request: pytest.FixtureRequest) -> str:
    return str(request.param)

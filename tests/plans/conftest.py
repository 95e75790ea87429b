"""Fixtures of the mission-plan format tests (samples live in pl_samples.py)."""

import copy

import pytest
from pl_samples import PLANS


@pytest.fixture(params=sorted(PLANS))
def plan(request):
    """Every kind of plan the project writes, one test each (a copy: tests may change it)."""
    return copy.deepcopy(PLANS[request.param])

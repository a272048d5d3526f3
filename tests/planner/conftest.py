"""Fixtures of the planner tests: N = 30 options and the benchmark shots (the two-target shot is in tests/conftest.py)."""

import pytest

from studykit.planner import PlannerOptions


@pytest.fixture(scope="session")
def options():
    return PlannerOptions(N=30)


@pytest.fixture(scope="session")
def bench_shots():
    from studykit.datasets.planner_shots import load

    return load()

"""Shared fixtures: the riverside example scene and small, fast editor settings."""

from __future__ import annotations

import pytest

from studykit.planner import PlannerOptions
from studykit.scene import example

#: Small plans and pictures: the tests check behaviour, not quality.
FAST = dict(options=PlannerOptions(N=20), preview_resolution=(96, 54), map_width_px=128, debounce_s=0.0)


@pytest.fixture(scope="session")
def scene():
    return example("riverside")


@pytest.fixture
def make_editor(scene):
    from studykit.editor import ShotEditor

    made = []

    def make(shot, **kw):
        ed = ShotEditor(shot, scene, **{**FAST, **kw})
        made.append(ed)
        return ed

    yield make
    for ed in made:
        ed.close(timeout=1.0)  # a solve still running ends on its own (daemon threads; atexit waits)

"""A live shot editor for JupyterLab: design a shot over the scene's map while the planner
re-plans it as you drag (issue 16).

:class:`ShotEditor` ``(shot_or_None, scene)`` — a top-down map (the renderer's
``render_top_down``) with draggable keyframes and heading arrows, a 320 × 180 camera preview
with the thirds grid and the projected target box, a time scrubber over the planned
trajectory, the paths of ``ours`` and one baseline re-planned with a warm start after every
edit (in a background thread, debounced, newest edit wins), framing-error and visibility
traces, the planner's warnings next to their keyframe, undo/redo, saving as a session file
and export through :mod:`studykit.io`. Every action is also a method, so notebooks and tests
drive it without a browser::

    from studykit.editor import ShotEditor, example_shot
    from studykit.scene import example
    scene = example("riverside")
    editor = ShotEditor(example_shot(scene), scene)
    editor                      # the widget, in JupyterLab
    editor.move(1, north_m=-60.0, east_m=-40.0)
    editor.wait()["ours"]       # the re-planned trajectory

The widget needs the ``editor`` extra (anywidget); the Python API does not.
"""

from __future__ import annotations

from ._draft import Draft
from ._examples import example_shot
from ._replan import KeyframeWarning, PlanResult
from ._views import MapView, PreviewPose
from .editor import DEFAULT_OPTIONS_N, ShotEditor

__all__ = ["ShotEditor", "DEFAULT_OPTIONS_N", "Draft", "KeyframeWarning", "PlanResult", "MapView", "PreviewPose",
           "example_shot"]

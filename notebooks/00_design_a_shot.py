# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 0. Design a shot
#
# The live shot editor (`studykit.editor.ShotEditor`): a top-down map of the scene with the
# keyframes as draggable markers and heading arrows, the camera preview of the selected
# keyframe (320 × 180, thirds grid, projected target box) and a time scrubber over the plan,
# and the paths of `ours` and a baseline, re-planned with a warm start after every edit.
#
# **With the mouse** (JupyterLab): drag a keyframe or the dot at its arrow's tip; *Add*, then
# click the map; draw a box on the preview to identify that keyframe's target; the arrow keys
# nudge the selected keyframe (Shift: 10×, PageUp/PageDown: altitude, `[` `]`: heading),
# Ctrl+Z / Ctrl+Y undo and redo. Warnings of the planner appear next to their keyframe.
# **From code**: every action is a method, as below.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (horizon 20, small map)
OUT_DIR = "study-output"
SCENE = "riverside"  # an example scene
LANDMARK = "water_tower"  # the object the starting shot circles
BASELINE = "ang"  # drawn beside ours: ang, lookat or ours-cf
N = None  # planner stages; None: 40 (20 when SMALL)
ORIGIN = (47.3769, 8.5417, 408.0)  # geodetic origin (lat, lon, alt) given to exports; arbitrary

# %%
from IPython.display import display

from studykit.pipeline.notebook import setup

root = setup(OUT_DIR)
from studykit import render
from studykit.editor import ShotEditor, example_shot
from studykit.pipeline.report import StudyOutput
from studykit.planner import PlannerOptions
from studykit.scene import example
from studykit.shot import GeoOrigin

scene = example(SCENE)
editor = ShotEditor(example_shot(scene, LANDMARK), scene, baseline=BASELINE,
                    options=PlannerOptions(N=N or (20 if SMALL else 40)), origin=GeoOrigin(*ORIGIN),
                    map_width_px=320 if SMALL else 640)
out = StudyOutput(root, "00-shot-editor", "0. Design a shot")
editor

# %% [markdown]
# ## Editing from code
# The same actions as the widget's. `wait()` returns when both methods have re-planned the
# current shot; the widget above shows the result too.

# %%
editor.nudge(1, d_north_m=-15.0, d_east_m=10.0)
editor.set_altitude(2, editor.keyframes[2].position[1] + 10.0)
plans = editor.wait()
traces = editor.wait_traces()
out.table(editor.plan_table(), "plans", "The edited shot's plans",
          "Plan wall time, flight time, framing error and the target's visible share per method.")
editor.plan_table()

# %%
out.table(editor.keyframe_table(), "keyframes", "Keyframes of the edited shot",
          "Position, heading, target and the warnings shown next to each keyframe.")
editor.keyframe_table()

# %%
fig = render.top_down_map(scene, [t for t in plans.values() if t is not None], width_px=300 if SMALL else 800)
out.figure(fig, "map", "The edited shot from above", "Both methods' plans of the edited shot.")
display(fig)

# %% [markdown]
# ## Save and export
# The shot as a session file (it loads back with `studykit.io.load_session`) and the `ours`
# plan as a Litchi mission.

# %%
folder = root / "editor"
folder.mkdir(parents=True, exist_ok=True)
saved = editor.save(folder / "designed.session.json", participant="designer")
report = editor.export(folder / "designed-litchi.csv")
out.note(f"Saved {saved.name}; {report}")
print(saved)
print(report)

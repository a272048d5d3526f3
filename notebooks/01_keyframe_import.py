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
# # 1. Participant keyframe import
#
# A study starts with the keyframes its participants designed. This notebook loads a folder of
# participant session files (`studykit.io.load_sessions`), shows the shots as a table, a
# top-down map of the keyframes over each scene and the keyframe images, and imports one real
# Google Earth tour to show that shots designed elsewhere come in the same way.
#
# **The example study's participants are simulated** (`studykit.datasets.example_study`, seeded): they
# stand in for real participants so the toolkit can run end to end; they are not people.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (2 shots, 160x90 pictures)
SESSIONS = "data/example-study"  # folder of participant session files
OUT_DIR = "study-output"  # the study output folder every notebook writes into
GOOGLE_EARTH_TOUR = "data/tours/example-tour.kml"  # a Google Earth .kml tour; '' to skip
MAX_SHOTS = None  # None: every shot (2 when SMALL)

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
import warnings

from studykit import io, render
from studykit.pipeline import figures, workflow

MAX_SHOTS = MAX_SHOTS or (2 if SMALL else None)
RESOLUTION = (160, 90) if SMALL else (480, 270)
out = StudyOutput(root, "01-keyframes", "1. Participant keyframe import")

# %% [markdown]
# ## The shots
# One row per shot: who designed it (and their experience), in which scene, how many keyframes.

# %%
table = workflow.load_study(locate(SESSIONS), MAX_SHOTS)
shots = table.drop(columns=["shot", "file"])
out.table(shots, "shots", "Shots of the simulated participants")
shots

# %%
people = (table.groupby("expertise")
          .agg(participants=("participant", "nunique"), shots=("shot_id", "size"), keyframes=("n_keyframes", "sum"))
          .reset_index())
out.table(people, "participants", "Participants by experience")
people

# %% [markdown]
# ## Keyframes over the scene
# One panel per shot (the first 12 of each scene): the keyframe cameras from above in their
# order, each with its view direction (the targets are identified in step 2).

# %%
scenes = workflow.load_scenes(table["scene"])
for name, group in table.groupby("scene"):
    fig = figures.keyframe_maps_figure(scenes[name], list(group["shot"]), max_shots=12,
                                       width_px=400 if SMALL else 1000)
    out.figure(fig, f"map-{name}", f"Keyframes in scene {name}, one shot per panel")
    display(fig)

# %% [markdown]
# ## Keyframe images
# What the participant saw at each keyframe of the first shot, with the box they drew around the target (yellow) and where they want it on screen (red cross).

# %%
shot = table["shot"][0]
images = [render.render_frame(scenes[shot.scene], kf.position, kf.yaw, kf.pitch, shot.fov_y, RESOLUTION)
          for kf in shot.keyframes]
fig = figures.keyframe_images_figure(images, shot)
out.figure(fig, "keyframes", f"Keyframe images of {shot.shot_id}")
fig

# %% [markdown]
# ## A real Google Earth tour
# The same `Shot` comes out of a KML tour (`studykit.io.load_shot`); anything the importer drops on purpose (roll, waits) is listed as a warning.

# %%
tour_path = locate(GOOGLE_EARTH_TOUR) if GOOGLE_EARTH_TOUR else None
if tour_path is not None and tour_path.is_file():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tour = io.load_shot(tour_path)
    for w in caught:
        out.note(f"{tour_path.name}: {w.message}")
        print("warning:", w.message)
    rows = [{"keyframe": i, "north_m": kf.position[0], "up_m": kf.position[1], "east_m": kf.position[2],
             "yaw_deg": kf.yaw_deg, "pitch_deg": kf.pitch_deg} for i, kf in enumerate(tour.keyframes)]
    import pandas as pd

    tour_table = pd.DataFrame(rows)
    out.table(tour_table, "tour", f"Keyframes imported from {tour_path.name} (local frame about its first camera)")
    fig = figures.camera_path_figure(tour, title=f"Camera path of the Google Earth tour {tour_path.name}")
    out.figure(fig, "tour", f"Google Earth tour {tour_path.name}")
    display(tour_table, fig)
else:
    out.note(f"No Google Earth tour at {GOOGLE_EARTH_TOUR!r}: that part was skipped.")
    print("no tour file; skipped")

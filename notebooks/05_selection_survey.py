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
# # 5. Clip selection and questionnaires
#
# As in the paper (§8.1), for each baseline the `K` shots whose baseline trajectory differs most
# from `ours` (the discrepancy of positions and camera angles) become the comparison items, so
# viewers see a visible difference. Their clips are rendered for both questionnaires — INTENT
# with the intended-position cross, AESTHETICS unmodified — with a still of each target, and the
# study definition the survey app serves is written to `survey/study.json`.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (1 item per baseline, 160x90, 5 fps)
OUT_DIR = "study-output"
BASELINES = ["ang", "lookat"]
K = None  # items per baseline; None: 5 (1 when SMALL)
STUDY_SEED = 2021  # left/right placement seed recorded in the study definition
RESOLUTION = None  # None: the demo's (320, 180) ((160, 90) when SMALL); a real study: [1280, 720] (render_items' default)
FPS = None  # None: 10 (5 when SMALL); a real study: 30
WORKERS = None  # processes of the batch (one job per shot); None: 1, as the renderer spreads each clip's frames over every core
DASK = None  # None: local processes; "local" or a scheduler address: Dask

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
import matplotlib.figure
import matplotlib.ticker

import os
from pathlib import Path

from studykit import batch, render, study
from studykit.pipeline import workflow

K = K or (1 if SMALL else 5)
RESOLUTION = tuple(RESOLUTION or ((160, 90) if SMALL else (320, 180)))
FPS = FPS or (5 if SMALL else 10)
out = StudyOutput(root, "05-survey", "5. Clip selection and questionnaires")
plans = workflow.load_plans(root / "plans")

# %% [markdown]
# ## Discrepancy-based selection
# Every shot ranked by its discrepancy to `ours`, per baseline; the top `K` are the items.

# %%
import pandas as pd

planned = {m: set(g["shot_id"]) for m, g in plans.groupby("method")}
ranking = pd.concat([study.select_clips(plans, b, k=len(planned["ours"] & planned[b])) for b in BASELINES],
                    ignore_index=True)  # every shot that has both plans, ranked
selection = ranking[ranking["rank"] <= K].reset_index(drop=True)
out.table(ranking, "ranking", "Discrepancy to ours of every shot, per baseline")
out.table(selection, "selection", f"Selected comparisons ({K} per baseline)")
fig = matplotlib.figure.Figure(figsize=(6.5, 3.2), dpi=110)
ax = fig.subplots()
for baseline, g in ranking.groupby("baseline", sort=False):
    ax.plot(g["rank"], g["discrepancy"], "-", marker=render.METHOD_MARKERS.get(baseline, "o"), ms=3,
            color=render.method_colour(baseline), label=f"{baseline} vs ours")
ax.axvline(K + 0.5, color="k", ls=":", lw=1, label=f"selected: rank ≤ {K}")
ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
ax.set_xlabel("rank of the shot (1 = largest discrepancy)")
ax.set_ylabel("discrepancy score")
ax.legend(fontsize=8)
ax.set_title("Discrepancy to ours per shot: Σ over 101 stages of position gap (m) + view-angle gap (°)", fontsize=8)
out.figure(fig, "discrepancy", "Discrepancy ranking per baseline (the paper's §8.1 selection)",
           caption="The paper's score adds metres of camera-position gap and degrees of view-angle gap at 101 "
                   "matching stages; it ranks shots and has no unit of its own.")
display(selection, fig)

# %% [markdown]
# ## Clips and target stills of every item

# %%
media = root / "survey" / "media"
with batch.make_executor(WORKERS or 1, DASK) as executor:
    files = workflow.render_survey_items(selection, plans, media, fps=FPS, resolution=RESOLUTION,
                                         target_resolution=RESOLUTION, executor=executor)
render.close_workers()  # the renderer's frame workers
cost = files.attrs["render"]
files["path"] = [Path(os.path.relpath(p, root)).as_posix() for p in files["path"]]  # relative: same on every machine
out.table(files, "media", "Media of the questionnaire items")
n_clips = int((files["kind"] == "clip").sum())
# CPU time grows with pixels x frames; the 1280x720, 30 fps set of a real study, scaled from this run
scale = (1280 * 720 * 30) / (RESOLUTION[0] * RESOLUTION[1] * FPS)
out.note(f"Survey clips rendered at {RESOLUTION[0]}x{RESOLUTION[1]}, {FPS:g} fps for the demo: {n_clips} clip files, "
         f"{cost['cpu_s']:.0f} s CPU ({cost['wall_s']:.0f} s wall for {cost['jobs']} shots). A perceptual study "
         f"needs 1280x720 at 30 fps (the default of studykit.study.render_items): about {cost['cpu_s'] * scale / 3600:.1f} "
         f"CPU hours for these items (x{scale:.0f} pixels x frames). Render them with "
         f"`python -m studykit.pipeline.demo --only 05 06 --param RESOLUTION=[1280,720] --param FPS=30` "
         f"(add --param DASK=<scheduler address> for a Dask cluster), or every plan's clip with "
         f"`studykit batch render <study folder>/plans -o clips-720p --resolution 1280x720 --fps 30 [--dask ADDRESS]`.",
         name="resolution", key=6)
print(f"{n_clips} clips, {cost['cpu_s']:.0f} s CPU")
files.head()

# %% [markdown]
# ## The study definition
# Both questionnaires with every item, the question and the five answers of the paper; left/right placement is drawn per participant from the recorded seed.

# %%
definition = study.build_survey(selection, media, root / "survey" / "study.json", study_seed=STUDY_SEED)
items = [{"questionnaire": q.id, "item": it.id, "shot_id": it.shot_id, "baseline": it.baseline,
          "discrepancy": it.discrepancy, "targets": len(it.targets)} for q in definition.questionnaires for it in q.items]
items = pd.DataFrame(items)
out.table(items, "items", "Questionnaire items")
print("serve it with: studykit survey serve", root / "survey" / "study.json")
items

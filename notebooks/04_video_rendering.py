# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 4. Video rendering
#
# The plans become videos with the CPU ray-casting renderer (`studykit.render`), one process per
# core through the batch layer. For a few shots: a clip per method, the side-by-side comparison
# the survey shows, and the INTENT version with the participant's intended position as a thin
# cross.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (160x90, 5 fps, one process)
OUT_DIR = "study-output"
N_SHOTS = 1  # shots to render clips for
METHODS = ["ours", "ang", "lookat"]
RESOLUTION = None  # None: (320, 180) ((160, 90) when SMALL)
FPS = None  # None: 15 (5 when SMALL)
ANTIALIAS = 1  # 1 ray per pixel for these previews; "adaptive" (edge supersampling) is the study clips' default
WORKERS = None  # processes of the batch; None: 1, as the renderer spreads each clip's frames over every core
DASK = None  # None: local processes; "local" or a scheduler address: Dask

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import batch, render
from studykit.pipeline import workflow

RESOLUTION = tuple(RESOLUTION or ((160, 90) if SMALL else (320, 180)))
FPS = FPS or (5 if SMALL else 15)
executor = batch.make_executor(WORKERS or 1, DASK)
out = StudyOutput(root, "04-rendering", "4. Video rendering")
plans = workflow.load_plans(root / "plans")
complete = [shot_id for shot_id, g in plans.groupby("shot_id") if set(METHODS) <= set(g["method"])]
chosen = complete[:N_SHOTS]  # the first shots planned with every method
subset = plans[plans["shot_id"].isin(chosen) & plans["method"].isin(METHODS)]

# %%
clips = workflow.render_clips(subset, root / "clips", resolution=RESOLUTION, fps=FPS, overlays=("label",), antialias=ANTIALIAS,
                              executor=executor, cache=root / "cache")
for r in clips.itertuples():
    out.media(r.clip, f"{r.shot_id}-{r.method}", f"{r.shot_id}: {r.method}")
clips[["shot_id", "method", "clip"]]

# %% [markdown]
# ## Side by side, as in the survey

# %%
pairs = []
for shot_id in chosen:
    mine = clips[clips["shot_id"] == shot_id].set_index("method")["clip"]
    for baseline in [m for m in METHODS if m != "ours"]:
        path = root / "clips" / shot_id / f"ours-vs-{baseline}.mp4"
        render.side_by_side(mine["ours"], mine[baseline], path, labels=["ours", baseline], progress=False)
        out.media(path, f"{shot_id}-ours-vs-{baseline}", f"{shot_id}: ours (left) vs {baseline} (right)")
        pairs.append(path)
display(video(pairs[0], width=2 * RESOLUTION[0]))

# %% [markdown]
# ## INTENT overlay
# The INTENT questionnaire shows where the participant wanted the target (thin red cross), so viewers can judge which video matches the intent.

# %%
first = subset[subset["shot_id"] == chosen[0]]
intent = workflow.render_clips(first[first["method"].isin(["ours", "ang"])], root / "clips", resolution=RESOLUTION,
                               fps=FPS, overlays=("intent", "label"), suffix="-intent", antialias=ANTIALIAS, executor=executor,
                               cache=root / "cache")
executor.shutdown()
render.close_workers()  # the renderer's frame workers of this scene
for r in intent.itertuples():
    out.media(r.clip, f"{r.shot_id}-{r.method}-intent", f"{r.shot_id}: {r.method} with the intended position")
display(video(intent["clip"].iloc[0], width=RESOLUTION[0]))

# %%
strip = render.frame_strip(workflow.load_scenes([first["scene"].iloc[0]])[first["scene"].iloc[0]],
                           list(first["trajectory"]), n=4, resolution=RESOLUTION)
out.figure(strip, "frames", f"Frames of {chosen[0]} per method")
strip

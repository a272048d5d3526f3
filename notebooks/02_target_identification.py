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
# # 2. Target identification
#
# The `ours` method needs, for every keyframe, the 3D cylinder around the target the participant
# meant (paper §5, Fig. 5). The pipeline (`studykit.identify`): (1) a saliency model proposes a
# box on the keyframe image, (2) the participant refines it, (3) rays through the box hit the
# scene, (4) DBSCAN clusters the hits, (5) a vertical cylinder is fitted to each cluster and
# (6) each keyframe gets the cylinder its box points at. The simulated participants' session
# files hold their refined boxes; this notebook runs steps 3–6 on every shot and writes the
# shots with their targets to `identified/` for planning.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests
SESSIONS = "data/example-study"
OUT_DIR = "study-output"
MAX_SHOTS = None  # None: every shot (2 when SMALL)
SALIENCY_MODEL = "spectral"  # spectral | fine (OpenCV) | deepgaze (needs weights)
EVALUATE = True  # compare centre, saliency and refined boxes against the true targets
EVAL_SHOTS = 24  # shots in that comparison, spread over the study; None: every shot
WORKERS = None  # processes of the identification and its evaluation; None: one per CPU (1 when SMALL)

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import batch, identify, render
from studykit.datasets import example_study
from studykit.pipeline import figures, workflow

MAX_SHOTS = MAX_SHOTS or (2 if SMALL else None)
RESOLUTION = (160, 90) if SMALL else (320, 180)
out = StudyOutput(root, "02-identification", "2. Target identification")
table = workflow.load_study(locate(SESSIONS), MAX_SHOTS)
scenes = workflow.load_scenes(table["scene"])

# %% [markdown]
# ## Steps 1–2: saliency proposal and refinement
# The saliency box of each keyframe image of the first shot (cyan) next to the participant's refined box (yellow).

# %%
shot = table["shot"][0]
images = [render.render_frame(scenes[shot.scene], kf.position, kf.yaw, kf.pitch, shot.fov_y, RESOLUTION)
          for kf in shot.keyframes]
maps = [identify.saliency_map(img, SALIENCY_MODEL) for img in images]
proposed = [identify.salient_box(m) for m in maps]
fig = figures.saliency_figure(images, maps, proposed, [kf.target_box for kf in shot.keyframes])
out.figure(fig, "saliency", f"Saliency proposals and refined boxes of {shot.shot_id}")
fig

# %% [markdown]
# In a live notebook the boxes are refined by dragging them in this widget (`box = refiners[i].box` afterwards); in a batch run the participants' boxes from the session files are used, through the same code path `identify.refine(keyframe, box)`.

# %%
widget, refiners = identify.refine_shot_widgets(images, proposed, shot_id=shot.shot_id)
display(widget)
refined_shot = shot.replace(keyframes=tuple(identify.refine(kf, kf.target_box) for kf in shot.keyframes))

# %% [markdown]
# ## Steps 3–6 for every shot
# One row per keyframe: rays cast, hits, the cluster it was given, the fitted cylinder and whether it is the object the simulated participant framed.

# %%
# one job per shot on a pool kept for the evaluation below (its workers keep their scenes)
executor = batch.make_executor(WORKERS or (1 if SMALL else None))
identified, report = workflow.identify_all(table, scenes, executor=executor, cache=root / "cache")
workflow.save_sessions(identified, root / "identified")
out.table(report, "keyframes", "Identification per keyframe")
accuracy = report["correct"].mean() if "correct" in report else float("nan")
out.note(f"{len(identified)} shots identified; {accuracy:.1%} of keyframes got their true target.")
report.head(12)

# %%
result = identify.identify(refined_shot, scenes[shot.scene])
fig = figures.identification_figure(result)
out.figure(fig, "point-cloud", f"Point cloud, clusters and fitted cylinders of {shot.shot_id}")
fig

# %% [markdown]
# ## Evaluation
# Which 2D box leads to the right 3D target? The paper's centre-box baseline, the saliency box without refinement and the participant's refined box, each with both assignment rules (box-centre ray among the box's own clusters, or the paper's keyframe centre ray).

# %%
if EVALUATE:
    step = max(1, len(table) // EVAL_SHOTS) if EVAL_SHOTS else 1
    sample = table.iloc[::step].head(EVAL_SHOTS or len(table))
    per_keyframe = example_study.evaluate_identification(sample, resolution=RESOLUTION, saliency_model=SALIENCY_MODEL,
                                                         executor=executor, cache=root / "cache")
    correct = per_keyframe[per_keyframe["correct"]]
    evaluation = (per_keyframe.groupby(["box", "assign"], sort=False)
                  .agg(keyframes=("correct", "size"), correct_share=("correct", "mean"), median_iou=("iou", "median"))
                  .join(correct.groupby(["box", "assign"], sort=False).agg(median_iou_when_correct=("iou", "median")))
                  .reset_index())
    out.table(evaluation, "evaluation", f"Target identification on {len(sample)} shots: box choice x assignment rule "
              "(simulated participants)",
              caption="correct_share: keyframes whose assigned cylinder lies mostly on the object the participant "
                      "framed. iou: volume IoU of the fitted cylinder and the object's true bounding cylinder, counted "
                      "as 0 when the keyframe got no target or a wrong one, so median_iou is 0 whenever fewer than "
                      "half of the keyframes are right; median_iou_when_correct is the fit of the right ones.")
    display(evaluation)
executor.shutdown()

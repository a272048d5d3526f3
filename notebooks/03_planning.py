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
# # 3. Planning
#
# Every shot is planned with the four methods — `ours` (framing and visibility terms), `ours-cf`
# (framing only), `ang` (keyframe angles) and `lookat` (keyframe centre rays into the scene) —
# through the batch layer (`studykit.batch.plan_all`): a local process pool by default, a Dask
# cluster with `DASK`, and an on-disk cache, so a re-run recomputes only what changed. For one
# shot: the paper's Fig. 6 comparison and a feasibility plot; then the metrics of every plan.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (horizon 30, one process)
OUT_DIR = "study-output"
METHODS = ["ours", "ours-cf", "ang", "lookat"]
N = None  # planner horizon in stages; None: 100 (30 when SMALL)
WORKERS = None  # processes; None: one per CPU (1 when SMALL)
DASK = None  # None: local process pool; "local": a Dask LocalCluster; or a scheduler address
FIG6_SHOT = None  # shot id of the Fig. 6 comparison; None: the first shot with a close approach
METRICS_FPS = 15.0  # frames per second at which framing and visibility are evaluated

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import batch, render
from studykit.pipeline import figures, workflow
from studykit.planner import PlannerOptions

options = PlannerOptions(N=N or (30 if SMALL else 100))
executor = batch.make_executor(WORKERS or (1 if SMALL else None), DASK)  # kept for every batch below
STRIP = dict(n=3, resolution=(160, 90)) if SMALL else dict(n=5, resolution=(320, 180))
out = StudyOutput(root, "03-planning", "3. Planning")
table = workflow.load_study(root / "identified")
scenes = workflow.load_scenes(table["scene"])
print(f"{len(table)} shots x {len(METHODS)} methods, N = {options.N}")

# %%
result = batch.plan_all(list(table["shot"]), METHODS, options, executor=executor, cache=root / "cache",
                        errors="collect")
print(result)
plans = workflow.plans_table(result, table)
workflow.save_plans(plans, root / "plans", options)
failed = result.table().query("not ok")
out.note(f"{len(plans)} of {len(result)} plans solved ({result.n_cached} from the cache); failed: "
         f"{', '.join(failed['job']) or 'none'}.")
out.table(workflow.timings_table(plans), "timings", "Solver wall-clock times (differ between runs)")
failed

# %% [markdown]
# ## Fig. 6: one shot, every method
# Frames of each method's video (thirds lines, target box), the paths from above, and the target's screen position over time against the desired one.

# %%
close = [s.shot_id for s in table["shot"] if s.metadata.get("close_approach")]
fig6 = FIG6_SHOT or (close[0] if close else table["shot_id"][0])
trajs = {r.method: r.trajectory for r in plans.itertuples() if r.shot_id == fig6}
scene = scenes[table.set_index("shot_id").loc[fig6, "scene"]]
strip = render.frame_strip(scene, list(trajs.values()), **STRIP)
out.figure(strip, "fig6-frames", f"Fig. 6 — frames per method ({fig6})")
strip

# %%
paths = render.top_down_map(scene, list(trajs.values()), width_px=300 if SMALL else 700)
out.figure(paths, "fig6-paths", f"Fig. 6 — paths from above ({fig6})")
screen = figures.screen_position_figure(trajs)
out.figure(screen, "fig6-screen", f"Fig. 6 — target screen position over time ({fig6})")
display(paths, screen)

# %% [markdown]
# ## Feasibility
# Speed, acceleration, yaw rate and gimbal pitch of the same shot against the vehicle limits it was planned for.

# %%
fig = figures.feasibility_figure(trajs)
out.figure(fig, "feasibility", f"Feasibility against the vehicle limits ({fig6})")
fig

# %% [markdown]
# ## Metrics over all shots
# Framing error (degrees from the desired direction), intent error (from the participant's stated position), visibility, jerk and the worst limit violation, per plan and per method.

# %%
metrics = workflow.metrics_table(plans, METRICS_FPS, executor=executor, cache=root / "cache")
executor.shutdown()
out.table(metrics, "metrics", "Metrics of every plan")
summary = workflow.method_summary(metrics)
out.table(summary, "summary", "Metrics per method over all shots")
summary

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
# # 3. Planning
#
# Every shot is planned with the four methods — `ours` (framing and visibility terms), `ours-cf`
# (framing only), `ang` (keyframe angles) and `lookat` (keyframe centre rays into the scene) —
# through the batch layer (`studykit.batch.plan_all`): a local process pool by default, a Dask
# cluster with `DASK`, and an on-disk cache, so a re-run recomputes only what changed. The plans
# are made in each shot's scene (`SCENE_AWARE`): the camera keeps `PlannerOptions.clearance_m`
# from every building, the reference is routed around them and `ours` keeps its target in sight
# — the paper's planner ignores the scene, and its plans are compared with these at the end.
# For one shot: the paper's Fig. 6 comparison and a feasibility plot; then the metrics of every plan.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (horizon 30, one process)
OUT_DIR = "study-output"
METHODS = ["ours", "ours-cf", "ang", "lookat"]
N = None  # planner horizon in stages; None: 100 (30 when SMALL)
WORKERS = None  # processes; None: one per CPU (1 when SMALL)
DASK = None  # None: local process pool; "local": a Dask LocalCluster; or a scheduler address
FIG6_SHOT = None  # shot id of the Fig. 6 comparison; None: by the rule below (largest ang-vs-ours discrepancy)
METRICS_FPS = 15.0  # frames per second at which framing and visibility are evaluated
SCENE_AWARE = True  # the study's plans keep clear of the scene; False: the paper's scene-free planner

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
                        errors="collect", scene_aware=SCENE_AWARE)
print(result)
plans = workflow.plans_table(result, table)
workflow.save_plans(plans, root / "plans", options)
failed = workflow.failed_plans(result)
out.note(f"{len(plans)} of {len(result)} plans solved ({result.n_cached} from the cache); "
         f"{len(failed)} failed" + (" (listed below with their reasons)." if len(failed) else "."))
if len(failed):
    out.table(failed, "failed", "Plans that failed, with the full reason", key=5)
warned = workflow.plan_warnings(result)  # what the planner warned about, per plan
if len(warned):
    out.table(warned, "warnings", "The planner's warnings (keyframes too close to a target to frame it whole, crops)")
out.table(workflow.timings_table(plans), "timings", "Solver wall-clock times (differ between runs)")
display(failed)
display(warned.groupby("method")["shot_id"].nunique().rename("plans with warnings") if len(warned) else "no planner warnings")

# %% [markdown]
# ## Fig. 6: one shot, every method
# Frames of each method's video (thirds lines, target box), the paths from above, and the
# target's screen position over time against the desired one. The shot is chosen by a rule,
# not by hand: among the shots every method solved, the one where `ang` departs most from
# `ours` (the paper's discrepancy, §8.1) — where the methods visibly disagree.

# %%
if FIG6_SHOT:
    fig6, rule = FIG6_SHOT, f"chosen by hand (FIG6_SHOT = {FIG6_SHOT!r})"
else:
    fig6, gap, n_complete = workflow.representative_shot(plans, METHODS, reference="ours", baseline="ang")
    rule = (f"the largest ang-vs-ours discrepancy ({gap:.0f} m + °) among the {n_complete} shots "
            f"that all {len(METHODS)} methods solved")
out.note(f"Fig. 6 shows {fig6}: {rule}.")
print(fig6, "-", rule)
trajs = {r.method: r.trajectory for r in plans.itertuples() if r.shot_id == fig6}
scene = scenes[table.set_index("shot_id").loc[fig6, "scene"]]
strip = render.frame_strip(scene, list(trajs.values()), **STRIP)
out.figure(strip, "fig6-frames", f"Fig. 6 — frames per method ({fig6})", caption=f"Shot {fig6}: {rule}.")
strip

# %%
paths = render.top_down_map(scene, list(trajs.values()), width_px=300 if SMALL else 700)
out.figure(paths, "fig6-paths", f"Fig. 6 — paths from above ({fig6})")
screen = figures.screen_position_figure(trajs)
out.figure(screen, "fig6-screen", f"Fig. 6 — target screen position over time ({fig6})", key=4,
           caption=f"Shot {fig6}: {rule}. Grey dashed: the desired position (drawn under the methods).")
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
out.table(metrics, "metrics", "Metrics of every plan")
summary = workflow.method_summary(metrics)
out.table(summary, "summary", "Metrics per method over all shots")
summary

# %% [markdown]
# ## In the scene: the paper's planner against the scene-aware one
# The paper plans without the scene: nothing keeps the camera out of the buildings or the
# target in sight. Every shot is planned here the other way too, and both sets are measured
# (`studykit.metrics.scene`: exact open3d distances to the scene mesh and ray casts to the
# target's surface). To keep the demo fast these are measured at `SCENE_FPS` = 5 frames per
# second, not at the video rate, so a brief pass closer than the sampled frames can be missed.

# %%
import pandas as pd

from studykit.metrics import summary as plan_summary

SCENE_FPS = 5.0  # low on purpose: a demo; the videos run at 30 fps
other = batch.plan_all(list(table["shot"]), METHODS, options, executor=executor, cache=root / "cache",
                       errors="collect", scene_aware=not SCENE_AWARE)
print(other)
mode = "scene-aware" if SCENE_AWARE else "scene-free"
other_mode = "scene-free" if SCENE_AWARE else "scene-aware"
by_mode = {mode: plans, other_mode: workflow.plans_table(other, table)}
# scene_summary of every plan, spread over the same workers (and kept in the cache)
scene_metrics = workflow.scene_metrics_table(by_mode, SCENE_FPS, executor=executor, cache=root / "cache")
executor.shutdown()
out.table(scene_metrics, "scene-metrics", f"Clearance and occlusion of every plan, scene-free and scene-aware ({SCENE_FPS:g} fps)")
per_method = scene_metrics.groupby(["method", "planning"], sort=False).agg(
    plans=("shot_id", "size"),
    shots_below_clearance=("min_clearance_m", lambda s: int((s < options.clearance_m).sum())),
    min_clearance_m=("min_clearance_m", "min"),
    occluded_frames_share=("occluded_share", "mean"),
    visible_unoccluded_share=("visible_unoccluded_share", "mean"),
).reset_index()
order = {m: i for i, m in enumerate(METHODS)}  # the methods in their usual order, both plannings of one together
per_method = per_method.sort_values(["method", "planning"], key=lambda c: c.map(order) if c.name == "method" else c)
out.table(per_method, "scene-summary", "Clearance and occlusion per method, scene-free and scene-aware planning", key=7,
          caption=f"{len(table)} shots, measured at {SCENE_FPS:g} fps on the scene mesh. shots_below_clearance: plans "
                  f"whose camera comes closer than clearance_m = {options.clearance_m:g} m to any scene triangle "
                  "(negative clearance: inside geometry); occluded_frames_share: mean over plans of the share of "
                  "frames with the target hidden by another object; visible_unoccluded_share: mean share of frames "
                  "with the target fully in frame and not occluded. Failed plans are not counted (see above).")
per_method

# %% [markdown]
# ### One shot, planned without and with the scene
# The shot is chosen by a rule: the one whose scene-free `ours` plan comes closest to the
# scene (smallest minimum clearance); beside it, the same shot planned with
# `plan(shot, "ours", options, scene=...)`, measured the same way.

# %%
free_ours = scene_metrics[(scene_metrics["method"] == "ours") & (scene_metrics["planning"] == "scene-free")]
aware_ours = by_mode["scene-aware"]
aware_ours = aware_ours[aware_ours["method"] == "ours"].set_index("shot_id")
free_ours = free_ours[free_ours["shot_id"].isin(aware_ours.index)]
if free_ours.empty:
    aware_shot = None
    out.note("No shot has both a scene-free and a scene-aware ours plan, so there is nothing to compare.")
    print("no ours plans to compare")
else:
    worst = free_ours.loc[free_ours["min_clearance_m"].idxmin()]
    aware_shot = worst["shot_id"]
    aware_rule = (f"the smallest minimum clearance of a scene-free ours plan: {worst['min_clearance_m']:.2f} m "
                  f"at t = {worst['min_clearance_time_s']:.1f} s from {worst['min_clearance_object']}")
    out.note(f"Scene-aware comparison on {aware_shot}: {aware_rule}.")
    print(aware_shot, "-", aware_rule)
    if worst["min_clearance_m"] >= options.clearance_m:
        # then the clearance rows are inactive and the two plans should nearly coincide
        out.note(f"Every scene-free ours plan here already keeps clearance_m = {options.clearance_m:g} m, so the "
                 "scene-aware plan is expected to differ little (only through the occlusion term).")
    frees = by_mode["scene-free"]
    free = frees[(frees["shot_id"] == aware_shot) & (frees["method"] == "ours")].iloc[0]
    aware = aware_ours.loc[aware_shot, "trajectory"]
    aware_scene = scenes[free["scene"]]

# %%
if aware_shot is not None:
    pair = {"ours, scene-free": free["trajectory"], "ours, scene-aware": aware}
    compare = pd.DataFrame([
        {"plan": name, **{k: plan_summary(t, SCENE_FPS, scene=aware_scene)[k] for k in
                          ("min_clearance_m", "occluded_share", "visible_unoccluded_share", "framing_median_deg", "solve_time_s")}}
        for name, t in pair.items()])
    out.table(compare, "scene-aware-comparison", f"Scene-free vs scene-aware ours on {aware_shot}",
              caption=f"{aware_rule}; measured at {SCENE_FPS:g} fps; solve times differ between runs "
                      "(the scene-aware one includes its ang initial guess and any re-solve).")
    labelled = [t.replace(method=name) for name, t in pair.items()]
    aware_map = render.top_down_map(aware_scene, labelled, width_px=300 if SMALL else 700)
    out.figure(aware_map, "scene-aware-paths", f"Scene-free vs scene-aware ours from above ({aware_shot})",
               caption=f"Shot {aware_shot}: {aware_rule}.")
    # from above a climb over a roof looks like no detour at all: the profile over time shows it
    aware_profile = figures.scene_profile_figure(dict(zip(pair, labelled)), aware_scene, options.clearance_m, fps=SCENE_FPS)
    out.figure(aware_profile, "scene-aware-profile", f"Clearance, height and target occlusion over time ({aware_shot})",
               caption="Exact distances to the scene mesh and the occlusion metric, per plan; dotted: "
                       f"clearance_m = {options.clearance_m:g} m and the occlusion threshold.")
    aware_strip = render.frame_strip(aware_scene, labelled, **STRIP)
    out.figure(aware_strip, "scene-aware-frames", f"Frames of the scene-free and scene-aware ours plans ({aware_shot})")
    display(compare, aware_map, aware_profile, aware_strip)

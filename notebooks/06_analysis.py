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
# # 6. Analysis
#
# The paper's §8.2: each answer is scored −2…2 so that positive means `ours` was preferred
# (flipped by the recorded left/right placement), averaged per respondent and comparison within
# each questionnaire, and tested against 0 (Wilcoxon signed-rank) and between experts and
# novices (Mann-Whitney U), with Holm's correction.
#
# **In the example the respondents are SIMULATED**: `studykit.pipeline.respondents.answer_survey`
# lets seeded simulated viewers take *the survey notebook 5 built* — its items, clips and
# left/right placements — through the survey app's own HTTP API (in-process), and this notebook
# analyses the app's admin export, exactly as it would a real study's. The viewers' preferences
# are **inputs** of the simulation (shown next to the results they produce), not findings. Give
# `RESPONSES` a real export (`studykit survey export`) to analyse a real study.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (40 simulated respondents)
OUT_DIR = "study-output"
RESPONSES = None  # path of a real response export; None: simulated respondents take the built survey
N_RESPONDENTS = None  # simulated respondents; None: 518 as in the paper (40 when SMALL)
PREFERENCE = {"ang": 0.5, "lookat": 0.8}  # simulated viewers' latent mean preference for ours (-2..2), per baseline
PARTICIPANT_SD = 0.4  # SD of a simulated viewer's own lean
ANSWER_SD = 0.9  # SD of the noise of each simulated answer
SEED = 2021

# %%
import json

import pandas as pd
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import analysis
from studykit.pipeline import respondents

out = StudyOutput(root, "06-analysis", "6. Analysis")
simulation = None
if RESPONSES:
    responses = analysis.load_responses(locate(RESPONSES, must_exist=True))
else:
    run = respondents.answer_survey(root / "survey" / "study.json", root / "survey", N_RESPONDENTS or (40 if SMALL else 518),
                                    preference=PREFERENCE, participant_sd=PARTICIPANT_SD, answer_sd=ANSWER_SD, seed=SEED)
    simulation = run.parameters
    responses = analysis.load_responses(run.export, simulated=True)
simulated = bool(responses.attrs.get("simulated"))
SIM = "SIMULATED DATA — " if simulated else ""
source = ("SIMULATED respondents answered the survey of notebook 5 through its HTTP API; analysed: the app's export "
          "survey/responses.csv. " if simulation else f"Responses from {RESPONSES}. ")
out.note(source + f"{responses['participant'].nunique()} participants, {len(responses)} answers, "
         f"{responses['item'].nunique()} items ({', '.join(sorted(responses['item'].unique())[:4])}, ...).")
responses.head()

# %% [markdown]
# ## The simulation's inputs
# What the simulated viewers were told to prefer: the results below can only recover these.

# %%
if simulation:
    inputs = pd.DataFrame([{"parameter": k, "value": json.dumps(v) if isinstance(v, (dict, list)) else str(v)}
                           for k, v in simulation.items() if k not in ("simulated", "definition")])
    out.table(inputs, "simulation", "SIMULATED DATA — the simulated respondents' parameters (inputs, not findings)",
              key=3)
    display(inputs)
    SIM_NOTE = ("SIMULATED respondents; their latent preference for ours (input): "
                + ", ".join(f"{k} {v:+.2f}" for k, v in simulation["preference"].items())
                + f"; viewer SD {simulation['participant_sd']}, answer SD {simulation['answer_sd']}, seed {simulation['seed']}")
else:
    SIM_NOTE = None

# %% [markdown]
# ## Wilcoxon signed-rank tests (the paper's results table)
# The summary first (n, V, z, p, Holm-corrected p, effect size r, mean and its 95 % CI), then
# every column of the test.

# %%
results = analysis.results_table(responses, padjust="holm")
summary = results[["questionnaire", "label", "n", "V", "z", "p_val", "p_holm", "r", "mean",
                   "ci95_t_low", "ci95_t_high", "stars"]].rename(columns={"label": "comparison", "p_val": "p"})
if SIM_NOTE:
    summary["simulated_preference"] = [simulation["preference"].get(c) for c in results["comparison"]]
out.table(summary, "summary", SIM + "Preference for ours: Wilcoxon signed-rank test against 0 (Holm over the rows)",
          caption=SIM_NOTE or "", key=1)
out.table(results, "results", SIM + "Wilcoxon signed-rank tests of the mean preference for ours (every column)")
summary

# %% [markdown]
# ## Fig. 8

# %%
fig8 = analysis.plot_results(results, note=SIM_NOTE)
out.figure(fig8, "fig8", SIM + "Fig. 8: mean preference for ours with 95 % CIs, from the survey's export",
           caption=SIM_NOTE or "", key=2)
fig8

# %% [markdown]
# ## Experts against novices (Mann-Whitney U)

# %%
experts = analysis.expert_novice_table(responses, padjust="holm")
out.table(experts, "experts", SIM + "Experts vs novices (Mann-Whitney U)", caption=SIM_NOTE or "")
experts

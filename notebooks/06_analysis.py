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
# novices (Mann-Whitney U), with Holm's correction. **In the example the responses are
# simulated** (`studykit.analysis.simulate_responses`, seeded); give `RESPONSES` the survey's
# export (`studykit survey export`) to analyse a real study.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (40 simulated respondents)
OUT_DIR = "study-output"
RESPONSES = None  # path of a real response export; None: simulated respondents
N_RESPONDENTS = None  # simulated respondents; None: 518 as in the paper (40 when SMALL)
SEED = 2021

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import analysis

out = StudyOutput(root, "06-analysis", "6. Analysis")
if RESPONSES:
    responses = analysis.load_responses(locate(RESPONSES, must_exist=True))
else:
    responses = analysis.simulate_responses(N_RESPONDENTS or (40 if SMALL else 518), seed=SEED)
    analysis.write_responses(responses, out.path("survey", "responses-simulated.csv"))
simulated = bool(responses.attrs.get("simulated"))
out.note(("SIMULATED respondents: " if simulated else "Real responses: ")
         + f"{responses['participant'].nunique()} participants, {len(responses)} answers.")
responses.head()

# %% [markdown]
# ## Wilcoxon signed-rank tests (the paper's results table)

# %%
results = analysis.results_table(responses, padjust="holm")
out.table(results, "results", ("SIMULATED DATA — " if simulated else "") + "Wilcoxon signed-rank tests of the mean preference for ours")
results

# %% [markdown]
# ## Fig. 8

# %%
fig8 = analysis.plot_results(results)
out.figure(fig8, "fig8", ("SIMULATED DATA — " if simulated else "") + "Fig. 8: mean preference for ours with 95 % CIs")
fig8

# %% [markdown]
# ## Experts against novices (Mann-Whitney U)

# %%
experts = analysis.expert_novice_table(responses, padjust="holm")
out.table(experts, "experts", ("SIMULATED DATA — " if simulated else "") + "Experts vs novices (Mann-Whitney U)")
experts

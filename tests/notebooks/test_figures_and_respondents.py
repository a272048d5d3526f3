"""One colour per method everywhere, the study figures, and the simulated respondents who take
the built survey through its HTTP API."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studykit import analysis, planner, render, study
from studykit.analysis import plot as analysis_plot
from studykit.pipeline import figures, respondents


def test_one_colour_and_marker_per_method_in_every_figure_module():
    # the planner's registry is the list of methods; the analysis keeps its own copy of the
    # table (it imports nothing of studykit but errors/_atomic)
    methods = list(planner.METHODS)
    assert set(methods) <= set(render.METHOD_COLOURS)
    assert analysis_plot.METHOD_COLOURS == render.METHOD_COLOURS
    assert analysis_plot.METHOD_MARKERS == render.METHOD_MARKERS
    assert figures.METHOD_COLOURS is render.METHOD_COLOURS
    assert len(set(render.METHOD_COLOURS.values())) == len(render.METHOD_COLOURS)


def test_fig8_uses_the_method_colours():
    import matplotlib.colors as mc

    responses = analysis.simulate_responses(30, seed=3)
    fig = analysis.plot_results(analysis.results_table(responses), note="SIMULATED; preference inputs ang +0.50")
    ax = fig.axes[0]
    by_label = {c.get_label(): mc.to_hex(c.lines[0].get_color()) for c in ax.containers}
    assert by_label == {"ANG vs OURS": render.METHOD_COLOURS["ang"], "LOOK-AT vs OURS": render.METHOD_COLOURS["lookat"]}
    assert any("SIMULATED" in t.get_text() for t in fig.texts), "the simulator's inputs are printed with Fig. 8"


def test_simulated_respondents_answer_the_built_survey_through_its_api(tmp_path):
    study.placeholder_study(tmp_path / "s", per_baseline=2)
    run = respondents.answer_survey(tmp_path / "s" / "study.json", tmp_path / "s", 12, seed=5, progress=False,
                                    preference={"ang": 2.0, "lookat": -2.0}, participant_sd=0.0, answer_sd=0.0)
    definition = study.load_definition(tmp_path / "s" / "study.json")
    data = analysis.load_responses(run.export, simulated=True)
    assert run.respondents == 12 and run.answers == len(data) == 12 * 4
    assert set(data["item"]) == {it.id for q in definition.questionnaires for it in q.items}
    assert run.parameters["simulated"] is True and run.parameters["preference"] == {"ang": 2.0, "lookat": -2.0}
    # with no noise every answer says what the preference says, on the side the server placed ours
    ours_right = data["right_method"] == "ours"
    expected = np.where(data["left_method"].isin(["ang"]) | data["right_method"].isin(["ang"]), 2, -2)
    answer = np.where(ours_right, data["answer"] - 3, 3 - data["answer"])
    assert (answer == expected).all(), data[["item", "left_method", "right_method", "answer"]]
    # both placements occur: the server, not the simulator, chose them
    assert ours_right.any() and (~ours_right).any()


@pytest.mark.slow
def test_same_seed_same_answers_although_tokens_differ(tmp_path):
    study.placeholder_study(tmp_path / "s", per_baseline=1)
    a = respondents.answer_survey(tmp_path / "s" / "study.json", tmp_path / "a", 8, seed=1, progress=False)
    b = respondents.answer_survey(tmp_path / "s" / "study.json", tmp_path / "b", 8, seed=1, progress=False)
    ra, rb = (analysis.results_table(analysis.load_responses(r.export, simulated=True)) for r in (a, b))
    ta, tb = (set(pd.read_csv(r.export)["participant"]) for r in (a, b))
    assert not ta & tb  # the app issued new tokens
    pd.testing.assert_frame_equal(ra, rb)


def test_scene_profile_figure_draws_what_the_scene_metrics_measure():
    # the clearance curve is metrics.scene.clearance itself (exact open3d distances), so its
    # minimum is the plotted marker; a trajectory without targets gets no occlusion line
    from studykit import scene as scene_mod
    from studykit.metrics import scene as ms
    from studykit.shot import Keyframe, Shot

    sc = scene_mod.example(scene_mod.available_examples()[0])
    shot = Shot((Keyframe(position=np.array([-30.0, 40.0, -30.0]), yaw=0.0, pitch=-0.3), Keyframe(position=np.array([30.0, 40.0, 30.0]), yaw=0.0, pitch=-0.3)),
                shot_id="profile")
    traj = planner.plan(shot, "ang", planner.PlannerOptions(N=20))
    fig = figures.scene_profile_figure({"ang": traj}, sc, clearance_m=4.0, fps=5.0)
    clearance_ax, height_ax, hidden_ax = fig.axes
    curve = clearance_ax.lines[0]
    expected = ms.clearance(traj, sc, 5.0)
    np.testing.assert_allclose(curve.get_ydata(), expected.distance_m)
    assert clearance_ax.lines[1].get_ydata()[0] == pytest.approx(expected.min_m)
    assert {4.0, 0.0} <= {ln.get_ydata()[0] for ln in clearance_ax.lines if len(ln.get_ydata()) == 2}
    assert len(height_ax.lines) == 1 and not any(len(ln.get_ydata()) > 2 for ln in hidden_ax.lines)

"""Holm's method, the results table, the expert-vs-novice table, Figure 8, import hygiene."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
from statsmodels.stats.multitest import multipletests

from studykit.analysis import (
    expert_novice_table,
    holm,
    load_responses,
    mannwhitney,
    participant_means,
    plot_results,
    results_table,
    save_figure,
    stars,
    wilcoxon,
    write_responses,
    write_table,
)
from studykit.errors import AnalysisError, StudykitWarning


def test_holm_by_hand():
    # Sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04; the running
    # maximum makes the last 0.06.
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])


@pytest.mark.parametrize("seed", range(5))
def test_holm_matches_statsmodels_and_pingouin(seed):
    p = np.random.default_rng(seed).uniform(0, 0.2, 7) ** 2
    expected = multipletests(p, method="holm")[1]  # statsmodels
    np.testing.assert_allclose(holm(p), expected, rtol=1e-12)
    np.testing.assert_allclose(holm(p), pg.multicomp(p, method="holm")[1], rtol=1e-12)


def test_holm_keeps_nan_out_of_the_family():
    adjusted = holm([0.01, np.nan, 0.02])
    np.testing.assert_allclose(adjusted, [0.02, np.nan, 0.02])
    with pytest.raises(AnalysisError, match=r"must lie in \[0, 1\]"):
        holm([0.5, 1.5])


def test_stars():
    assert [stars(p) for p in (0.0004, 0.004, 0.04, 0.4, float("nan"))] == [
        "***", "**", "*", "n.s.", ""
    ]


def test_results_table_concatenates_one_row_per_group(study):
    table = results_table(study, padjust="holm", n_boot=500)
    assert table[["questionnaire", "comparison", "label"]].values.tolist() == [
        ["INTENT", "ang", "ANG vs OURS"], ["INTENT", "lookat", "LOOK-AT vs OURS"],
        ["AESTHETICS", "ang", "ANG vs OURS"], ["AESTHETICS", "lookat", "LOOK-AT vs OURS"],
    ]
    assert all(name.isidentifier() for name in table.columns)
    means = participant_means(study)
    first = means[(means["questionnaire"] == "INTENT") & (means["comparison"] == "ang")]
    alone = wilcoxon(first["mean_score"].to_numpy(), n_boot=500)
    for column in alone.columns:
        assert table[column].iat[0] == alone[column].iat[0]
    np.testing.assert_allclose(table["p_holm"], holm(table["p_val"]))
    assert table["stars"].tolist() == [stars(p) for p in table["p_holm"]]
    # Simulated data is labelled in attrs, title and a column that survives CSV export.
    assert table.attrs["simulated"] is True
    assert table.attrs["title"].endswith("SIMULATED DATA")
    assert (table["data"] == "SIMULATED").all()


def test_results_table_from_real_looking_data_is_not_labelled(write_csv, small_rows, row):
    rows = small_rows + [
        row(participant=f"q{i}", item="ang-1", answer=a, age=20, experience="none")
        for i, a in enumerate([4, 5, 4, 3, 5, 4])
    ]
    with pytest.warns(StudykitWarning, match=r"INTENT ANG vs OURS: wilcoxon: only 7 ranked"):
        table = results_table(load_responses(write_csv(rows)), n_boot=200)
    assert "data" not in table.columns
    assert "SIMULATED" not in table.attrs["title"]


def test_expert_novice_table_matches_mannwhitney(study):
    table = expert_novice_table(study, padjust="holm")
    means = participant_means(study)
    group = means[(means["questionnaire"] == "AESTHETICS") & (means["comparison"] == "lookat")]
    expert = group["experience"].isin(["professional", "hobby"])
    alone = mannwhitney(group.loc[expert, "mean_score"], group.loc[~expert, "mean_score"])
    row = table[(table["questionnaire"] == "AESTHETICS") & (table["comparison"] == "lookat")]
    assert row["U"].iat[0] == alone["U"].iat[0]
    assert row["p_val"].iat[0] == alone["p_val"].iat[0]
    assert row["n_experts"].iat[0] + row["n_novices"].iat[0] == 160
    assert {"U2", "RBC", "method", "p_holm", "stars"} <= set(table.columns)
    assert table.attrs["title"].endswith("SIMULATED DATA")


def test_expert_novice_table_needs_both_groups(row):
    frame = pd.DataFrame([row(participant=f"p{i}", experience="none") for i in range(4)])
    with pytest.raises(AnalysisError, match="has 0 experts and 4 novices"):
        expert_novice_table(load_responses(frame))


def test_expert_novice_table_reports_unknown_experience(study):
    blanked = study.copy()
    blanked.loc[blanked["participant"] == "SIM-0001", "experience"] = np.nan
    with pytest.warns(StudykitWarning, match="1 participants without a stated experience"):
        table = expert_novice_table(blanked)
    assert (table["n_experts"] + table["n_novices"] == 159).all()


def test_padjust_is_checked(study):
    with pytest.raises(AnalysisError, match="padjust='bonferroni' is not one of"):
        results_table(study, padjust="bonferroni", n_boot=100)


def test_write_table_csv_and_text(tmp_path, study):
    table = results_table(study, n_boot=200)
    csv_path = write_table(table, tmp_path / "results.csv")
    back = pd.read_csv(csv_path)
    assert (back["data"] == "SIMULATED").all() and len(back) == 4
    text = write_table(table, tmp_path / "results.txt").read_text(encoding="utf-8")
    assert text.splitlines()[0].endswith("SIMULATED DATA")
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(AnalysisError, match="must end in .csv or .txt"):
        write_table(table, tmp_path / "results.xlsx")


def test_figure8_is_saved_as_png_and_svg(tmp_path, study):
    table = results_table(study, padjust="holm", n_boot=200)
    fig = plot_results(table)
    assert fig.axes[0].get_title().endswith("SIMULATED DATA")
    png, svg = save_figure(fig, tmp_path / "fig8.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = svg.read_text(encoding="utf-8")
    assert "SIMULATED DATA" in text and "LOOK-AT vs OURS" in text and "INTENT" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig8.png", "fig8.svg"]
    # Four means with their intervals, stars from p_holm, and the zero line.
    ax = fig.axes[0]
    assert sorted(t.get_text() for t in ax.texts) == sorted(table["stars"])
    assert any(list(line.get_ydata()) == [0.0, 0.0] for line in ax.lines)


def test_figure_from_unsimulated_table_has_plain_title(study):
    table = results_table(study, n_boot=200)
    table = table.drop(columns="data")
    table.attrs = {"simulated": False}
    fig = plot_results(table, ci="boot")
    assert "SIMULATED" not in fig.axes[0].get_title()
    assert "bootstrap" in fig.axes[0].get_title()


def test_plot_and_save_errors(tmp_path, study):
    table = results_table(study, n_boot=200)
    with pytest.raises(AnalysisError, match="ci='normal' must be 't' or 'boot'"):
        plot_results(table, ci="normal")
    with pytest.raises(AnalysisError, match="lacks columns"):
        plot_results(table.drop(columns="mean"))
    with pytest.raises(AnalysisError, match="does not exist"):
        save_figure(plot_results(table), tmp_path / "missing" / "fig8")


def test_simulated_csv_round_trip_keeps_the_label(tmp_path, study):
    path = write_responses(study, tmp_path / "sim.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error", StudykitWarning)  # no missing answers in `study`
        table = results_table(load_responses(path), n_boot=200)
    assert table.attrs["simulated"] is True


def test_analysis_imports_no_heavy_libraries(tmp_path):
    # Writing a table exercises the shared atomic writer, the one other studykit module allowed.
    code = (
        "import sys, studykit.analysis as a; "
        "t = a.results_table(a.simulate_responses(20, seed=1), n_boot=50); "
        f"a.write_table(t, {str(tmp_path / 'results.csv')!r}); "
        "heavy = [m for m in ('casadi', 'open3d', 'torch', 'cv2') if m in sys.modules]; "
        "studykit_modules = sorted(m for m in sys.modules if (m == 'studykit' or m.startswith('studykit.')) "
        "and not m.startswith('studykit.analysis')); "
        "print(heavy, studykit_modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "[] ['studykit', 'studykit._atomic', 'studykit._response_columns', 'studykit.errors']"
    assert (tmp_path / "results.csv").is_file()

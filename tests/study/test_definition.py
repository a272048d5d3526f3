"""Study definition (schema, build, load) and the recorded left/right placement."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import SurveyError
from studykit.study import (
    ANSWER_LABELS,
    build_survey,
    item_order,
    load_definition,
    participant_seed,
    placement,
    validate_definition,
)
from studykit.study.definition import definition_from_dict

from .conftest import make_media, tiny_selection

EXAMPLE = Path(__file__).resolve().parents[2] / "survey" / "example" / "study.json"


def test_answer_labels_are_the_papers():
    # Quoted from the paper, §8.1 ("The five responses are: ...").
    assert ANSWER_LABELS == (
        "shot on the left side frames the objects much more pleasing",
        "shot on the left side frames the objects more pleasing",
        "both frame the scene the same",
        "shot on the right side frames the objects more pleasing",
        "shot on the right side frames the objects much more pleasing",
    )


def test_built_definition_has_both_questionnaires_with_the_same_items(definition):
    assert definition.questionnaire_ids == ["INTENT", "AESTHETICS"]
    intent, aesthetics = definition.questionnaires
    assert intent.item_ids == aesthetics.item_ids == ["ang-01", "ang-02", "lookat-01", "lookat-02"]
    assert intent.overlay == "intended-cross" and aesthetics.overlay == "none"
    assert "intended" in intent.question and aesthetics.question == "Which shot frames the objects aesthetically more pleasing?"
    item = intent.item("lookat-02")
    assert set(item.clips) == {"ours", "lookat"}
    assert item.clips["ours"].endswith("lookat-02/ours-intent.mp4")
    assert aesthetics.item("lookat-02").clips["ours"].endswith("lookat-02/ours-aesthetics.mp4")
    assert definition.media_file(item.targets[0]).is_file()
    assert definition.study_seed == 20210508


def test_round_trip_keeps_the_digest(definition, tmp_path):
    from studykit.study import save_definition

    # Saved elsewhere, media paths stay relative to the original folder: copy root semantics.
    again = definition_from_dict(json.loads(json.dumps(definition.to_dict())), root=definition.root)
    assert again == definition and again.digest == definition.digest
    out = definition.root / "copy.json"
    save_definition(definition, out)
    assert load_definition(out).digest == definition.digest


def test_yaml_definition_reads_the_same(definition):
    path = definition.root / "study.yaml"
    path.write_text(yaml.safe_dump(definition.to_dict(), allow_unicode=True), encoding="utf-8")
    assert load_definition(path).digest == definition.digest


def _broken(definition, edit):
    data = copy.deepcopy(definition.to_dict())
    edit(data)
    return data


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.pop("study_seed"), "'study_seed' is a required property"),
        (lambda d: d["questionnaires"][0]["answer_labels"].pop(), r"\$.questionnaires\[0\].answer_labels"),
        (lambda d: d["questionnaires"][0].update(id="OTHER"), r"\$.questionnaires\[0\].id"),
        (lambda d: d["questionnaires"][1]["items"][0].update(id="bad id!"), r"items\[0\].id"),
        (lambda d: d["questionnaires"][0]["items"][0]["clips"].pop("ours"), "clips"),
        (lambda d: d["questionnaires"][0]["items"][0]["clips"].update(ang="/etc/passwd"), "clips.ang"),
        (lambda d: d["questionnaires"][0]["items"][1].update(id="ang-01"), "appears twice"),
        (lambda d: d["questionnaires"][0]["items"][0].update(baseline="lookat"), "exactly the keys"),
        (lambda d: d["questionnaires"][1]["items"][0].update(shot_id="other"), "same comparison"),
        (lambda d: d.update(extra=1), "Additional properties"),
        (lambda d: d["questionnaires"].append(d["questionnaires"][0]), "appears twice|too long|is expected to be"),
    ],
)
def test_schema_and_rules_name_the_json_path(definition, edit, message):
    with pytest.raises(SurveyError, match=message):
        validate_definition(_broken(definition, edit), "study.json")


def test_missing_media_is_named(definition, tmp_path):
    data = _broken(definition, lambda d: d["questionnaires"][0]["items"][0]["clips"].update(ours="nope/x.mp4"))
    path = definition.root / "broken.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(SurveyError, match=r"nope/x.mp4"):
        load_definition(path)
    assert load_definition(path, check_media=False).questionnaires[0].items[0].clips["ours"] == "nope/x.mp4"


def test_bad_files_are_named(tmp_path):
    bad = tmp_path / "s.json"
    bad.write_text('{"title": ', encoding="utf-8")
    with pytest.raises(SurveyError, match=r"s.json: line 1 column 11"):
        load_definition(bad)
    with pytest.raises(SurveyError, match="unknown study definition format"):
        load_definition(tmp_path / "s.toml")
    with pytest.raises(SurveyError, match="not found"):
        load_definition(tmp_path / "missing.json")


def test_build_names_missing_media(tmp_path):
    selection = tiny_selection()
    make_media(tmp_path / "media", selection.iloc[:1])
    with pytest.raises(SurveyError, match=r"media file\(s\) missing.*ang-02"):
        build_survey(selection, tmp_path / "media", tmp_path / "study.json", study_seed=1)
    assert not (tmp_path / "study.json").exists()


def test_build_from_csv_and_random_seed_is_recorded(tmp_path):
    selection = tiny_selection(1)
    make_media(tmp_path / "media", selection, questionnaires=("AESTHETICS",))
    selection.to_csv(tmp_path / "selection.csv", index=False)
    built = build_survey(tmp_path / "selection.csv", tmp_path / "media", tmp_path / "study.json",
                         questionnaires=("AESTHETICS",))
    assert load_definition(tmp_path / "study.json").study_seed == built.study_seed
    with pytest.raises(SurveyError, match="missing columns"):
        build_survey(selection.drop(columns=["rank"]), tmp_path / "media", tmp_path / "x.json")


def test_example_definition_is_valid():
    if not EXAMPLE.is_file():
        pytest.fail(f"the example study definition {EXAMPLE} is missing")
    example = load_definition(EXAMPLE, check_media=False)
    assert {q.id for q in example.questionnaires} == {"INTENT", "AESTHETICS"}
    assert all(len(q.items) == 10 for q in example.questionnaires)


# ---------------------------------------------------------------------- placement


def test_placement_is_reproducible_from_the_recorded_seed():
    seed = participant_seed(20210508, "tokenA")
    assert seed == participant_seed(20210508, "tokenA")
    assert seed != participant_seed(20210508, "tokenB") != participant_seed(1, "tokenA")
    assert 0 <= seed < 2**63
    sides = [placement(seed, f"ang-0{i}", "ours", "ang") for i in range(1, 6)]
    assert sides == [placement(seed, f"ang-0{i}", "ours", "ang") for i in range(1, 6)]
    assert all(set(s) == {"ours", "ang"} for s in sides)


def test_placement_is_a_fair_coin():
    n = 4000
    left = sum(placement(participant_seed(7, f"t{i}"), "ang-01", "ours", "ang")[0] == "ours" for i in range(n))
    # Binomial(4000, 0.5): sd = sqrt(n)/2 ≈ 31.6; 4 sd either side.
    assert abs(left - n / 2) < 4 * (n**0.5) / 2


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**63 - 1), st.lists(st.text(min_size=1, max_size=8), min_size=1, max_size=12, unique=True))
def test_item_order_is_a_permutation(seed, ids):
    order = item_order(seed, ids)
    assert sorted(order) == sorted(ids) and order == item_order(seed, ids)
    assert item_order(seed, ids, shuffle=False) == ids


@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, True])
def test_bad_seeds_are_refused(seed):
    with pytest.raises(SurveyError, match="seed"):
        placement(seed, "a", "ours", "ang")


def test_cli_build_and_serve_report_errors(tmp_path, capsys):
    from studykit.study.cli import main

    selection = tiny_selection(1)
    make_media(tmp_path / "media", selection)
    selection.to_csv(tmp_path / "selection.csv", index=False)
    out = tmp_path / "new" / "folder" / "study.json"  # created by build (issue 17)
    args = ["survey", "build", str(tmp_path / "selection.csv"), "--media", str(tmp_path / "media"), "--out", str(out)]
    assert main([*args, "--seed", "5"]) == 0
    assert load_definition(out).study_seed == 5
    assert main([*args[:4], str(tmp_path / "nothing"), *args[5:]]) == 1
    assert "not a folder" in capsys.readouterr().err
    assert main(["survey", "serve", str(tmp_path / "missing.json")]) == 1
    assert "study definition not found" in capsys.readouterr().err

"""Reading and validating the survey's response CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studykit.analysis import COLUMNS, load_responses, score, simulate_responses, write_responses
from studykit.errors import AnalysisError, StudykitWarning
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


def test_valid_file_loads_with_typed_columns(write_csv, small_rows):
    df = load_responses(write_csv(small_rows))
    assert list(df.columns) == list(COLUMNS)
    assert df["answer"].tolist() == [4.0, 2.0, 5.0, 1.0]
    assert str(df["started_at"].dt.tz) == "UTC"
    assert df["started_at"].iloc[0] == pd.Timestamp("2026-05-04T13:02:11Z")
    assert df["age"].tolist() == [24, 24, 31, 31]
    assert df["placement_seed"].dtype == "Int64"
    assert df.attrs["simulated"] is False


def test_missing_answers_are_kept_as_nan_and_counted(write_csv, small_rows):
    small_rows[1]["answer"] = ""
    small_rows[3]["answer"] = ""
    small_rows[3]["answered_at"] = ""
    with pytest.warns(StudykitWarning, match=r"2 of 4 answers are missing \(lines 3, 5\)"):
        df = load_responses(write_csv(small_rows))
    assert len(df) == 4
    assert df["answer"].isna().tolist() == [False, True, False, True]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("answer", "6", r"answer: outside 1–5 at line 3 \(got '6'\)"),
        ("answer", "0", r"answer: outside 1–5 at line 3"),
        ("answer", "2.5", r"answer: not a whole number at line 3"),
        ("answer", "left", r"answer: not a number at line 3"),
        ("left_method", "gebhardt", r"left_method: unknown values \['gebhardt'\] at line 3"),
        ("right_method", "", r"right_method: no recorded placement at line 3"),
        ("left_method", "", r"left_method: no recorded placement at line 3"),
        ("questionnaire", "intent", r"questionnaire: unknown values \['intent'\] at line 3"),
        ("experience", "expert", r"experience: unknown values \['expert'\] at line 3"),
        ("started_at", "yesterday", r"started_at: not an ISO 8601 time at line 3"),
        ("age", "-3", r"age: outside 0–130 at line 3"),
        ("placement_seed", "x1", r"placement_seed: not a number at line 3"),
        ("participant", "", r"participant: empty at line 3"),
    ],
)
def test_bad_values_name_field_and_line(write_csv, small_rows, field, value, message):
    small_rows[1][field] = value
    with pytest.raises(AnalysisError, match=message):
        load_responses(write_csv(small_rows))


def test_ours_must_be_on_exactly_one_side(write_csv, small_rows):
    small_rows[2]["right_method"] = "ours"  # ours vs ours
    small_rows[3]["right_method"] = "ang"  # lookat vs ang, no ours
    with pytest.raises(AnalysisError, match=r"'ours' not on exactly one side at lines 4, 5"):
        load_responses(write_csv(small_rows))


def test_item_answered_twice_names_both_lines(write_csv, small_rows):
    small_rows.append(dict(small_rows[0], answer="2"))
    with pytest.raises(AnalysisError, match=r"same item answered more than once at lines 2, 6"):
        load_responses(write_csv(small_rows))


def test_same_item_in_both_questionnaires_is_not_a_duplicate(write_csv, small_rows):
    small_rows.append(dict(small_rows[0], questionnaire="AESTHETICS"))
    assert len(load_responses(write_csv(small_rows))) == 5


def test_item_must_always_name_the_same_comparison(write_csv, small_rows):
    small_rows[2]["right_method"] = "lookat"  # p2's ang-1 compares lookat
    with pytest.raises(AnalysisError, match=r"INTENT item 'ang-1' compare 'ours' with different"):
        load_responses(write_csv(small_rows))


def test_answer_before_start_is_an_error(write_csv, small_rows):
    small_rows[0]["answered_at"] = "2026-05-04T13:00:00Z"
    with pytest.raises(AnalysisError, match=r"answered_at: earlier than started_at at line 2"):
        load_responses(write_csv(small_rows))


def test_demographics_must_be_constant_per_participant(write_csv, small_rows):
    small_rows[1]["experience"] = "professional"
    with pytest.raises(AnalysisError, match=r"experience: participants \['p1'\] give different"):
        load_responses(write_csv(small_rows))


def test_all_problems_are_reported_together(write_csv, small_rows):
    small_rows[0]["answer"] = "9"
    small_rows[2]["left_method"] = "foo"
    with pytest.raises(AnalysisError, match=r"2 problem\(s\)") as info:
        load_responses(write_csv(small_rows))
    assert "answer: outside 1–5 at line 2" in str(info.value)
    assert "left_method: unknown values ['foo'] at line 4" in str(info.value)


def test_missing_column_is_named(write_csv, small_rows):
    columns = tuple(c for c in COLUMNS if c != "right_method")
    with pytest.raises(AnalysisError, match=r"missing columns \['right_method'\]"):
        load_responses(write_csv(small_rows, columns=columns))


def test_unknown_file_and_empty_file(tmp_path):
    with pytest.raises(AnalysisError, match="response file not found"):
        load_responses(tmp_path / "nope.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(AnalysisError, match="file is empty"):
        load_responses(empty)
    header_only = tmp_path / "header.csv"
    header_only.write_text(",".join(COLUMNS) + "\n")
    with pytest.raises(AnalysisError, match="contains no responses"):
        load_responses(header_only)


def test_dataframe_input_names_index_labels(small_rows):
    frame = pd.DataFrame(small_rows, index=["a", "b", "c", "d"])
    frame.loc["c", "answer"] = "7"
    with pytest.raises(AnalysisError, match=r"answer: outside 1–5 at row c"):
        load_responses(frame)


def test_offset_times_are_converted_to_utc(write_csv, small_rows):
    small_rows[0]["started_at"] = "2026-05-04T15:02:11+02:00"
    df = load_responses(write_csv(small_rows))
    assert df["started_at"].iloc[0] == pd.Timestamp("2026-05-04T13:02:11Z")


def test_write_then_load_round_trip(tmp_path):
    sim = simulate_responses(12, seed=3, missing_rate=0.1)
    path = write_responses(sim, tmp_path / "sim.csv")
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    with pytest.warns(StudykitWarning, match="answers are missing"):
        back = load_responses(path)
    pd.testing.assert_frame_equal(back, sim, check_dtype=False)
    # The CSV has nowhere to store attrs; the SIM- participant tokens carry the flag.
    assert back.attrs["simulated"] is True
    assert np.isnan(back["answer"]).sum() == np.isnan(sim["answer"]).sum() > 0


def test_schema_document_matches_the_loader(tmp_path):
    doc = Path(__file__).resolve().parents[2] / "survey" / "responses-schema.md"
    if not doc.is_file():
        pytest.skip(f"{doc} is not in this checkout")
    text = doc.read_text(encoding="utf-8")
    for column in COLUMNS:
        assert f"| `{column}` |" in text
    example = text.split("```csv\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "example.csv"
    path.write_text(example, encoding="utf-8")
    with pytest.warns(StudykitWarning, match="1 of 3 answers are missing"):
        df = load_responses(path)
    # The document says: +1 (right side, answer 4), +1 (left side, answer 2), missing.
    scores = score(df)["score"].tolist()
    assert scores[:2] == [1.0, 1.0] and np.isnan(scores[2])


def _lines_with(path: Path, after_line: int, insert: str) -> Path:
    """The CSV at ``path`` with ``insert`` placed after file line ``after_line``."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    path.write_text("".join(lines[:after_line]) + insert + "".join(lines[after_line:]), encoding="utf-8")
    return path


def test_blank_lines_do_not_shift_the_named_line(write_csv, small_rows):
    # Issue 14: the line named was the row index + 2, wrong after a blank line.
    small_rows[2]["answer"] = "9"  # the third data row: file line 4 before the blank lines
    path = _lines_with(write_csv(small_rows), 2, "\n\n")  # two blank lines after line 2
    with pytest.raises(AnalysisError, match=r"answer: outside 1–5 at line 6 \(got '9'\)"):
        load_responses(path)


def test_a_quoted_line_break_does_not_shift_the_named_line(write_csv, small_rows):
    # A gender answer typed with a line break: one CSV record over two file lines.
    small_rows[0]["gender"] = "prefer\nnot to say"
    small_rows[1]["gender"] = "prefer\nnot to say"
    small_rows[3]["answer"] = "x"
    # header 1, rows 0 and 1 on lines 2–3 and 4–5, row 2 on line 6, row 3 on line 7
    with pytest.raises(AnalysisError, match=r"answer: not a number at line 7 \(got 'x'\)"):
        load_responses(write_csv(small_rows))


def test_more_fields_than_the_header_names_the_line(write_csv, small_rows):
    path = _lines_with(write_csv(small_rows), 3, "p9,INTENT,ang-1,s,ang,ours,3,,,,,,,extra\n")
    with pytest.raises(AnalysisError, match=r"line 4 has 14 fields; the header has 13"):
        load_responses(path)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blank_after=st.lists(st.integers(0, 2), min_size=5, max_size=5), bad=st.integers(0, 3),
       broken=st.lists(st.booleans(), min_size=4, max_size=4))
def test_named_line_is_where_the_bad_row_is(tmp_path, small_rows, blank_after, bad, broken):
    """Whatever blank lines and quoted line breaks come before it, the line named is the
    one where the bad row starts."""
    import csv
    import io

    rows = [dict(r) for r in small_rows]
    for r, b in zip(rows, broken):
        if b:
            r["gender"] = "line one\nline two"
    rows[bad]["answer"] = "7"
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    start = {}
    line = out.getvalue().count("\n") + blank_after[0]  # the last line written: header, blanks
    out.write("\n" * blank_after[0])
    for k, r in enumerate(rows):
        start[k] = line + 1
        before = out.getvalue().count("\n")
        writer.writerow(r)
        line += out.getvalue().count("\n") - before
        out.write("\n" * blank_after[k + 1])
        line += blank_after[k + 1]
    path = tmp_path / "responses.csv"
    path.write_text(out.getvalue(), encoding="utf-8")
    with pytest.raises(AnalysisError, match=rf"answer: outside 1–5 at line {start[bad]} \(got '7'\)"):
        load_responses(path)

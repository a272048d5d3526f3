"""Importer defects found on real files (issue 14), each pinned by a test that fails without
its fix: Litchi action slots and the take-off origin, QGC's per-vehicle default speed."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from studykit.errors import StudykitWarning
from studykit.io import export, load_shot
from studykit.io.litchi import LITCHI_COLUMNS


def _litchi_row(lat, lon, alt, actions=()):
    """A Litchi CSV row (full layout): gimbal mode 2, pitch −10, altitude above take-off;
    ``actions`` (type, param) pairs fill the first slots, the others are ``fill``."""
    row = {c: "0" for c in LITCHI_COLUMNS}
    row.update({"latitude": f"{lat}", "longitude": f"{lon}", "altitude(m)": f"{alt}", "heading(deg)": "90",
                "gimbalmode": "2", "gimbalpitchangle": "-10", "photo_timeinterval": "-1", "photo_distinterval": "-1"})
    for i, (kind, param) in enumerate(actions, start=1):
        row[f"actiontype{i}"], row[f"actionparam{i}"] = str(kind), str(param)
    return ",".join(row[c] for c in LITCHI_COLUMNS)


def _write_litchi(path, rows):
    path.write_text(",".join(LITCHI_COLUMNS) + "\n" + "\n".join(rows) + "\n")
    return path


def test_litchi_zero_filled_action_slots_are_no_actions(tmp_path):
    # Unused slots written as "0,0" (a stay of 0 ms) instead of Litchi's "-1,0": 14 of the 15
    # slots of each line. The warning used to list every line 14 times as "stay".
    path = _write_litchi(tmp_path / "m.csv", [
        _litchi_row(47.0, 8.0, 30, actions=[(1, 0)]),
        _litchi_row(47.001, 8.0, 30, actions=[(0, 2000), (1, 0)]),
        _litchi_row(47.002, 8.0, 30),
    ])
    with pytest.warns(StudykitWarning) as rec:
        load_shot(path, origin=(47.0, 8.0, 400.0))
    actions = [str(w.message) for w in rec if "dropped waypoint actions" in str(w.message)]
    assert len(actions) == 1
    # line 3 has a real stay (2000 ms); lines 2 and 3 take a photo, each named once
    assert actions[0].endswith("dropped waypoint actions: take photo at lines [2, 3]; stay at lines [3]")


def test_litchi_without_origin_warns_and_names_the_option(tmp_path, trajectory):
    # A Litchi file has heights above take-off and no take-off point: re-imported without
    # origin= the shot's geodetic heights were silently off by the origin's altitude (408 m).
    path = tmp_path / "m.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        export(trajectory, path, position_tolerance_m=0.2)
    with pytest.warns(StudykitWarning, match=r"without origin=.*off by the real take-off altitude.*pass origin="):
        bare = load_shot(path)
    assert bare.origin.alt_m == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", StudykitWarning)  # with the origin: no such warning
        again = load_shot(path, origin=trajectory.shot.origin)
    first = trajectory.states[0, :3]
    np.testing.assert_allclose(again.keyframes[0].position, first, atol=0.05)
    assert again.origin.alt_m + again.keyframes[0].position[1] == pytest.approx(408.0 + first[1], abs=0.05)


def _plan(tmp_path, vehicle_type):
    items = [
        {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, 0, 47.0 + i * 1e-3, 8.0, 30], "autoContinue": True}
        for i in range(3)
    ]
    mission = {"cruiseSpeed": 15, "hoverSpeed": 5, "items": items, "plannedHomePosition": [47.0, 8.0, 400.0]}
    if vehicle_type is not None:
        mission["vehicleType"] = vehicle_type
    path = tmp_path / f"v{vehicle_type}.plan"
    path.write_text(json.dumps({"fileType": "Plan", "mission": mission, "version": 1}))
    return path


@pytest.mark.parametrize(
    ("vehicle_type", "speed"),
    [(2, 5.0), (13, 5.0), (None, 5.0), (1, 15.0), (20, 15.0)],  # quad, hexa, unknown; fixed wing, VTOL quad
)
def test_qgc_plan_default_speed_follows_the_vehicle(tmp_path, vehicle_type, speed):
    # QGC's plan format: hoverSpeed is the forward speed of multirotors, cruiseSpeed that of
    # fixed-wing and VTOL vehicles (the import used cruiseSpeed for all: 15 m/s for a quad).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        shot = load_shot(_plan(tmp_path, vehicle_type))
    assert shot.metadata["speed_m_s"] == [speed] * 3


def test_qgc_plan_export_writes_its_speed_as_hover_speed(tmp_path, trajectory):
    path = tmp_path / "m.plan"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        export(trajectory, path, position_tolerance_m=0.2)
    mission = json.loads(path.read_text())["mission"]
    assert mission["vehicleType"] == 2 and mission["hoverSpeed"] == mission["cruiseSpeed"] > 0

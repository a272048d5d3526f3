"""No lost edit: 50 fast random edits, sent the way the widget sends them while the
re-planner applies results on its own thread, end in exactly the shot the API reports — and
the plans, the widget's state and an independent replay of the same edits agree with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit.editor import Draft, example_shot
from studykit.editor._draft import keep_aim, keyframe_at
from studykit.errors import EditorError

pytest.importorskip("anywidget", reason="the widget needs the editor extra (anywidget)")


def _random_message(rng, keyframes) -> dict:
    n = len(keyframes)
    i = int(rng.integers(n))
    kind = rng.choice(["nudge", "nudge", "move", "heading", "add", "delete", "reorder", "undo", "redo"])
    if kind == "nudge":
        return {"action": "nudge", "index": i, "d_north_m": float(rng.normal(0, 4)), "d_east_m": float(rng.normal(0, 4)),
                "d_up_m": float(rng.normal(0, 1))}
    if kind == "move":
        return {"action": "move", "index": i, "north_m": float(rng.uniform(-260, 0)), "east_m": float(rng.uniform(-260, 60))}
    if kind == "heading":
        # within 30° of the target's bearing: ours refuses keyframes that look away from it
        kf = keyframes[i]
        bearing = math.degrees(math.atan2(kf.target.center[2] - kf.position[2], kf.target.center[0] - kf.position[0]))
        return {"action": "heading", "index": i, "yaw_deg": bearing + float(rng.uniform(-30, 30))}
    if kind == "add":
        return {"action": "add", "north_m": float(rng.uniform(-250, 0)), "east_m": float(rng.uniform(-250, 50)),
                "at": int(rng.integers(n + 1))}
    if kind == "delete":
        return {"action": "delete", "index": i}
    if kind == "reorder":
        return {"action": "reorder", "index": i, "to": int(rng.integers(n))}
    return {"action": kind}


class Replay:
    """The same edits on plain drafts, with its own undo stack (no threads, no editor)."""

    def __init__(self, draft: Draft, ground) -> None:
        self.stack, self.at, self.ground = [draft], 0, ground

    @property
    def draft(self) -> Draft:
        return self.stack[self.at]

    def apply(self, msg: dict) -> None:
        d, a = self.draft, msg["action"]
        if a == "undo":
            self.at = max(0, self.at - 1)
            return
        if a == "redo":
            self.at = min(len(self.stack) - 1, self.at + 1)
            return
        if a == "nudge":
            kf = d.keyframes[msg["index"]]
            pos = kf.position + np.array([msg["d_north_m"], msg["d_up_m"], msg["d_east_m"]])
            new = d.replace_keyframe(msg["index"], keep_aim(kf, pos, d.limits), "nudge")
        elif a == "move":
            kf = d.keyframes[msg["index"]]
            pos = np.array([msg["north_m"], kf.position[1], msg["east_m"]])
            new = d.replace_keyframe(msg["index"], keep_aim(kf, pos, d.limits), "move")
        elif a == "heading":
            kf = d.keyframes[msg["index"]]
            new = d.replace_keyframe(msg["index"], kf.replace(yaw=math.radians(msg["yaw_deg"])), "heading")
        elif a == "add":
            new = d.insert(keyframe_at(d, msg["north_m"], msg["east_m"], None, None, None, None, self.ground), msg["at"])
        elif a == "delete":
            new = d.delete(msg["index"])
        else:
            new = d.reorder(msg["index"], msg["to"])
        del self.stack[self.at + 1:]
        self.stack.append(new)
        self.at += 1


def test_fifty_fast_random_edits_end_in_the_shot_the_api_reports(make_editor, scene):
    shot = example_shot(scene, "water_tower", n_keyframes=4)
    ed = make_editor(shot)
    ed.widget  # noqa: B018 - the view: messages go the widget's way, and its traits are checked below
    view = ed._view
    replay = Replay(Draft.of(shot, scene.name), scene.ground_height)
    rng = np.random.default_rng(16)
    applied = 0
    while applied < 50:
        msg = _random_message(rng, ed.keyframes)
        n = len(ed.keyframes)
        if (msg["action"] == "delete" and n <= 3) or (msg["action"] == "add" and n >= 4):
            continue  # 3 or 4 keyframes: one planner problem size, built once (a new size costs seconds)
        before = ed.version
        try:
            replay.apply(msg)
        except EditorError:
            expected_error = True
        else:
            expected_error = False
        status = view.handle(msg) if not expected_error else None
        if expected_error:
            # the editor rejects the same edit, with the same reason, and changes nothing
            with pytest.raises(EditorError):
                getattr(ed, {"nudge": "nudge", "move": "move", "heading": "set_heading", "add": "add_keyframe",
                             "delete": "delete", "reorder": "reorder"}[msg["action"]])(**_kwargs(msg))
            assert ed.version == before
            continue
        assert status is None or not status.startswith("nothing") or msg["action"] in ("undo", "redo")
        applied += 1
    plans = ed.wait(120)
    final = ed.shot
    assert final.to_dict() == replay.draft.shot.to_dict()
    for m, traj in plans.items():
        assert traj is not None and traj.shot is not None and traj.shot == final, m
    state = view.widget.state
    assert state["version"] == ed.version
    got = [[k["north"], k["up"], k["east"]] for k in state["keyframes"]]
    np.testing.assert_array_equal(got, final.positions)
    assert view.widget.plans["version"] == ed.version
    assert all(v["status"] == "ok" for v in view.widget.plans["methods"].values())


def _kwargs(msg: dict) -> dict:
    a = msg["action"]
    if a == "nudge":
        return {"i": msg["index"], "d_north_m": msg["d_north_m"], "d_east_m": msg["d_east_m"], "d_up_m": msg["d_up_m"]}
    if a == "move":
        return {"i": msg["index"], "north_m": msg["north_m"], "east_m": msg["east_m"]}
    if a == "heading":
        return {"i": msg["index"], "yaw_deg": msg["yaw_deg"]}
    if a == "add":
        return {"north_m": msg["north_m"], "east_m": msg["east_m"], "index": msg["at"]}
    if a == "delete":
        return {"i": msg["index"]}
    return {"i": msg["index"], "new_index": msg["to"]}

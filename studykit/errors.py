"""The error hierarchy of studykit.

Every error a user can cause is one of these, with a message that names the file, field or
argument at fault and says what was expected, so that it can be fixed without reading code.
Subclasses also derive from the built-in exception a Python user would catch for that kind
of problem (``ValueError`` for bad values, ``RuntimeError`` for failed computations).
"""

from __future__ import annotations

import contextlib
import warnings

__all__ = [
    "studykit_warnings",
    "StudykitError",
    "ShotError",
    "PlanningError",
    "FormatError",
    "SceneError",
    "RenderError",
    "IdentifyError",
    "FlightError",
    "SurveyError",
    "AnalysisError",
    "BatchError",
    "ReportError",
    "StudykitWarning",
    "EditorError",
    "MissingDependency",
    "PlannerArgumentError",
    "DemoError",
    "WorkflowError",
    "ExampleStudyError",
]


class StudykitError(Exception):
    """Base class of every error studykit raises on purpose."""


class ShotError(StudykitError, ValueError):
    """A shot, keyframe or target is invalid (names the keyframe index and field)."""


class PlanningError(StudykitError, RuntimeError):
    """A trajectory could not be planned (names the shot, method and solver status)."""


class FormatError(StudykitError, ValueError):
    """A file is not what it claims to be (names the file, line or JSON path)."""


class SceneError(StudykitError, ValueError):
    """A scene or mesh is unusable (empty mesh, unknown object id, bad parameters)."""


class RenderError(StudykitError, RuntimeError):
    """A frame or video could not be rendered or encoded."""


class IdentifyError(StudykitError, ValueError):
    """Target identification failed for a keyframe (names the keyframe)."""


class FlightError(StudykitError, RuntimeError):
    """A flight could not start or had to be aborted (names the check or the vehicle's reason)."""


class SurveyError(StudykitError, ValueError):
    """A study definition, survey request or export is invalid."""


class AnalysisError(StudykitError, ValueError):
    """Response data cannot be analysed as asked (names the rows or columns)."""


class BatchError(StudykitError, RuntimeError):
    """A batch job failed (names the job and wraps its cause)."""


class ReportError(StudykitError, ValueError):
    """A study output folder or one of its items cannot be written or read as a report."""


class StudykitWarning(UserWarning):
    """Something was dropped or approximated on purpose; the message lists what."""


class EditorError(StudykitError, ValueError):
    """A shot editor action cannot be done as asked (names the action, keyframe and value)."""


class CommandRejected(FlightError):
    """A MAVLink command was acknowledged with a result other than ``MAV_RESULT_ACCEPTED``.

    ``command`` and ``result`` are the MAVLink numbers, ``result_name`` e.g.
    ``"MAV_RESULT_FAILED"``, ``status_text`` the autopilot's latest explanation (or "").
    """

    def __init__(self, message: str, *, command: int, result: int, result_name: str, status_text: str = ""):
        super().__init__(message)
        self.command = int(command)
        self.result = int(result)
        self.result_name = result_name
        self.status_text = status_text


class SurveyRequestError(SurveyError):
    """A survey web request that is refused: ``status`` is the HTTP status (always 4xx),
    ``message`` says what was expected, ``back`` is the app-relative link a participant can
    follow from the error page (None: no link)."""

    def __init__(self, status: int, message: str, back: str | None = None):
        super().__init__(message)
        self.status = int(status)
        self.message = message
        self.back = back


class MissingDependency(StudykitError, ImportError):
    """An optional dependency of the part being used is not installed; the message names the
    ``pip install 'studykit[extra]'`` line that brings it."""


class PlannerArgumentError(StudykitError, ValueError):
    """A planner argument is invalid (unknown method, wrong type, bad option): names the
    argument and what was expected. Infeasible shots stay :class:`PlanningError`."""


class DemoError(StudykitError, RuntimeError):
    """A study notebook of the demo failed (names the notebook, the cell and the error)."""


class WorkflowError(StudykitError, ValueError):
    """A study step got inputs it cannot use (names the folder, shot or column)."""


class ExampleStudyError(StudykitError, RuntimeError):
    """The example-study generator could not design a valid shot (names the participant, shot
    and scene)."""


@contextlib.contextmanager
def studykit_warnings():
    """Collect the :class:`StudykitWarning` s raised inside the block — every one (``always``:
    a repeated message is recorded again) — into the yielded list of
    ``warnings.WarningMessage``; other warnings are re-issued when the block ends, so none is
    lost. For callers that show studykit's warnings themselves (the editor's badges, a batch
    job's ``stats["warnings"]``)."""
    ours: list = []
    log: list = []
    try:
        with warnings.catch_warnings(record=True) as log:
            warnings.simplefilter("always")
            yield ours
    finally:
        ours.extend(w for w in log if issubclass(w.category, StudykitWarning))
        for w in log:
            if not issubclass(w.category, StudykitWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

"""Participant session files: the shots one participant designed in one scene.

A session file is JSON validated against the published schema ``session.schema.json``
(shipped in this package; a copy lives in the repository's ``data/schemas/``). Each shot has
keyframes with position, yaw, pitch, optional field of view, target cylinder, target box,
intended screen position and free-text description. :func:`load_sessions` reads a study
folder into one pandas table with a row per shot.

Numbers are rounded where they enter the file, to the digits that carry meaning
(:data:`SESSION_DECIMALS`: metres to 1 µm, degrees to 1e-7°, screen coordinates to 1e-6):
the last bits of a float differ between machines, and a file promises its values to those
digits (:data:`SESSION_TOLERANCE`), not bit for bit.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import FormatError, ShotError
from ..model import VehicleLimits
from ..shot import Shot
from ._common import ImportOptions, atomic_write_text, read_json, warn
from ._format import FormatSpec

__all__ = [
    "EXPERTISE",
    "Session",
    "session_schema",
    "session_from_dict",
    "session_to_dict",
    "load_session",
    "save_session",
    "load_sessions",
    "SESSION_DECIMALS",
    "SESSION_TOLERANCE",
    "session_unit",
]

#: The paper's expert/novice split: professional and hobby videographers, and novices.
EXPERTISE = ("professional", "hobby", "none")
FORMAT_TAG = "studykit-session"
VERSION = 1


@dataclasses.dataclass(frozen=True)
class Session:
    """One participant's shots in one scene. ``expertise`` is one of :data:`EXPERTISE`.
    Every shot carries the session's ``participant`` and ``scene``."""

    participant: str
    expertise: str
    scene: str
    shots: tuple[Shot, ...]
    created: str | None = None
    tool: str | None = None
    notes: str | None = None
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.participant, str) or not self.participant:
            raise ShotError(f"Session.participant must be a non-empty string, got {self.participant!r}")
        if self.expertise not in EXPERTISE:
            raise ShotError(f"Session.expertise must be one of {EXPERTISE}, got {self.expertise!r}")
        if not isinstance(self.scene, str) or not self.scene:
            raise ShotError(f"Session.scene must be a non-empty string, got {self.scene!r}")
        shots = tuple(self.shots)
        if not shots:
            raise ShotError(f"Session of participant {self.participant!r} has no shots; expected at least one")
        ids = [s.shot_id for s in shots]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ShotError(f"Session of participant {self.participant!r}: duplicate shot_id(s) {dup}")
        shots = tuple(s.replace(participant=self.participant, scene=self.scene) for s in shots)
        object.__setattr__(self, "shots", shots)
        object.__setattr__(self, "metadata", dict(self.metadata))


@functools.lru_cache(maxsize=1)
def _schema_text() -> str:
    return resources.files("studykit.io").joinpath("session.schema.json").read_text(encoding="utf-8")


def session_schema() -> dict:
    """The published JSON Schema of session files (a fresh copy)."""
    return json.loads(_schema_text())


@functools.lru_cache(maxsize=1)
def _validator():
    import jsonschema

    schema = session_schema()
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def _validate(data: Any, path) -> None:
    errors = sorted(_validator().iter_errors(data), key=lambda e: (list(e.absolute_path), e.message))
    if errors:
        shown = [f"{e.json_path}: {e.message}" for e in errors[:5]]
        more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
        raise FormatError(f"{path}: not a valid session file (schema session.schema.json): " + "; ".join(shown) + more)


def _shot_from_entry(entry: Mapping[str, Any], i: int, data: Mapping[str, Any], path) -> Shot:
    kfs = [{k: v for k, v in kf.items() if k != "fov_y_deg"} for kf in entry["keyframes"]]
    kf_fovs = [kf.get("fov_y_deg") for kf in entry["keyframes"]]
    metadata = dict(entry.get("metadata", {}))
    fov = entry.get("fov_y_deg")
    given = [f for f in kf_fovs if f is not None]
    if given:
        if fov is None:
            fov = given[0]
        if any(f is None or f != fov for f in kf_fovs):
            metadata["keyframe_fov_y_deg"] = kf_fovs
            warn(
                f"{path}: $.shots[{i}]: keyframes have different fov_y_deg {kf_fovs}; the shot uses {fov}° "
                "(the planner has one field of view per shot); the list is kept in metadata['keyframe_fov_y_deg']"
            )
    if "description" in entry:
        metadata["description"] = entry["description"]
    d = {
        "shot_id": entry["shot_id"],
        "scene": data["scene"],
        "participant": data["participant"]["id"],
        "fov_y_deg": fov if fov is not None else 50.0,
        "resolution": entry.get("resolution", [1280, 720]),
        "limits": entry.get("limits") or None,
        "keyframes": kfs,
        "metadata": metadata,
        "origin": entry.get("origin"),
    }
    try:
        return Shot.from_dict(d)
    except ShotError as exc:
        raise FormatError(f"{path}: $.shots[{i}]: {exc}") from None


def session_from_dict(data: Any, path="<session>") -> Session:
    """A Session from parsed JSON, validated against the schema (errors name ``path`` and
    the JSON path)."""
    _validate(data, path)
    shots = tuple(_shot_from_entry(e, i, data, path) for i, e in enumerate(data["shots"]))
    p = data["participant"]
    try:
        return Session(
            participant=p["id"], expertise=p["expertise"], scene=data["scene"], shots=shots,
            created=data.get("created"), tool=data.get("tool"), notes=p.get("notes"),
            metadata=data.get("metadata", {}),
        )
    except ShotError as exc:
        raise FormatError(f"{path}: {exc}") from None


def _shot_entry(shot: Shot) -> dict[str, Any]:
    d = shot.to_dict()
    metadata = dict(d["metadata"])
    entry: dict[str, Any] = {"shot_id": d["shot_id"]}
    if "description" in metadata:
        entry["description"] = metadata.pop("description")
    kf_fovs = metadata.pop("keyframe_fov_y_deg", None)
    entry["fov_y_deg"] = d["fov_y_deg"]
    entry["resolution"] = d["resolution"]
    if shot.limits != VehicleLimits():
        entry["limits"] = d["limits"]
    if "origin" in d:
        entry["origin"] = d["origin"]
    if metadata:
        entry["metadata"] = metadata
    kfs = d["keyframes"]
    if kf_fovs is not None and len(kf_fovs) == len(kfs):
        kfs = [dict(kf, fov_y_deg=f) if f is not None else kf for kf, f in zip(kfs, kf_fovs)]
    entry["keyframes"] = kfs
    return entry


def session_to_dict(session: Session) -> dict[str, Any]:
    participant: dict[str, Any] = {"id": session.participant, "expertise": session.expertise}
    if session.notes is not None:
        participant["notes"] = session.notes
    d: dict[str, Any] = {"format": FORMAT_TAG, "version": VERSION, "participant": participant, "scene": session.scene}
    if session.created is not None:
        d["created"] = session.created
    if session.tool is not None:
        d["tool"] = session.tool
    if session.metadata:
        d["metadata"] = dict(session.metadata)
    d["shots"] = [_round_entry(_shot_entry(s)) for s in session.shots]
    return d


#: Decimal digits kept in session files, per unit: the digits that carry meaning. Metres to
#: 1 µm, angles in degrees to 1e-7° (1.7e-9 rad), screen coordinates (−1…1 across half the
#: image) to 1e-6 (a thousandth of a pixel at 4K), latitude/longitude to 1e-9° (0.1 mm).
#: Beyond these, digits differ between CPUs and BLAS builds (the last bits of a float): the
#: reproducibility promise of a session file is its values to these digits, i.e. two writes
#: of the same computation agree to one unit of the last digit kept (:data:`SESSION_TOLERANCE`).
SESSION_DECIMALS = {"m": 6, "deg": 7, "screen": 6, "geo_deg": 9}
#: What "the same values" means between two session files: one unit of the last digit kept
#: (two nearly equal numbers can round to neighbouring digits), plus float slack.
SESSION_TOLERANCE = {unit: 1.5 * 10.0 ** -digits for unit, digits in SESSION_DECIMALS.items()}

_SCREEN_KEYS = ("target_box", "intended_screen")
_GEO_KEYS = ("lat_deg", "lon_deg")


def session_unit(key: str) -> str | None:
    """The unit class (a key of :data:`SESSION_DECIMALS`) of a session field name, or None
    for fields that are not rounded (counts, limits, metadata)."""
    if key in _SCREEN_KEYS:
        return "screen"
    if key in _GEO_KEYS:
        return "geo_deg"
    if key.endswith("_deg"):
        return "deg"
    if key.endswith("_m"):
        return "m"
    return None


def _rounded(value, digits: int):
    if isinstance(value, float):
        out = round(value, digits)
        return 0.0 if out == 0 else out  # no "-0.0" in files
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    return value


def _round_fields(d: dict[str, Any]) -> dict[str, Any]:
    """``d`` with every float of a known unit rounded to :data:`SESSION_DECIMALS`."""
    out = {}
    for key, value in d.items():
        unit = session_unit(key)
        if unit is not None:
            out[key] = _rounded(value, SESSION_DECIMALS[unit])
        elif isinstance(value, dict) and key in ("target", "origin"):
            out[key] = _round_fields(value)
        else:
            out[key] = value
    return out


def _round_entry(entry: dict[str, Any]) -> dict[str, Any]:
    """A shot entry rounded at the file boundary: keyframes, targets, field of view, origin
    (limits and free metadata stay as given)."""
    out = _round_fields({k: v for k, v in entry.items() if k not in ("keyframes", "limits", "metadata")})
    for key in ("limits", "metadata"):
        if key in entry:
            out[key] = entry[key]
    out["keyframes"] = [_round_fields(kf) for kf in entry["keyframes"]]
    return {k: out[k] for k in entry}  # the entry's key order


def load_session(path) -> Session:
    """Read and validate one session file."""
    path = Path(path)
    return session_from_dict(read_json(path, "studykit session"), path)


def save_session(session: Session, path) -> Path:
    """Write ``session`` atomically as JSON (validated against the schema first)."""
    if not isinstance(session, Session):
        raise FormatError(f"save_session: expected a Session, got {type(session).__name__}")
    path = Path(path)
    d = session_to_dict(session)
    try:
        text = json.dumps(d, indent=2, ensure_ascii=False, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{path}: session cannot be written as JSON ({exc}); shot metadata must be plain JSON values") from None
    _validate(json.loads(text), path)
    atomic_write_text(path, text + "\n")
    return path


def load_sessions(folder, pattern: str = "*.json"):
    """Every session file in ``folder`` (``pattern``, sorted) as a pandas DataFrame, one row
    per shot: participant, expertise, scene, shot_id, n_keyframes, has_targets,
    has_intended_screen, description, file, shot (the Shot). All bad files are reported
    together in one FormatError."""
    import pandas as pd

    folder = Path(folder)
    if not folder.is_dir():
        raise FormatError(f"{folder}: not a folder; expected a folder of session files")
    files = sorted(folder.glob(pattern))
    if not files:
        raise FormatError(f"{folder}: no session files matching {pattern!r}")
    rows, errors, seen = [], [], {}
    for f in files:
        try:
            s = load_session(f)
        except FormatError as exc:
            errors.append(str(exc))
            continue
        for shot in s.shots:
            key = (s.participant, s.scene, shot.shot_id)
            if key in seen:
                errors.append(f"{f}: shot {shot.shot_id!r} of participant {s.participant!r} in scene {s.scene!r} "
                              f"is also in {seen[key]}")
                continue
            seen[key] = f
            rows.append({
                "participant": s.participant,
                "expertise": s.expertise,
                "scene": s.scene,
                "shot_id": shot.shot_id,
                "n_keyframes": len(shot.keyframes),
                "has_targets": shot.has_targets,
                "has_intended_screen": any(kf.intended_screen is not None for kf in shot.keyframes),
                "description": shot.metadata.get("description"),
                "file": str(f),
                "shot": shot,
            })
    if errors:
        raise FormatError(f"{len(errors)} problem(s) in {folder}:\n" + "\n".join(errors))
    return pd.DataFrame(rows)


def _load(path: Path, opts: ImportOptions) -> list[Shot]:
    return list(load_session(path).shots)


def _sniff(text: str) -> bool:
    return f'"{FORMAT_TAG}"' in text


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("session", (".json",), "studykit participant session (JSON, session.schema.json)",
        load=_load,
        sniff=_sniff),
)

"""The study definition: questionnaires, items, question texts, answer labels and media.

A definition is a JSON (or YAML) file validated against ``study-definition.schema.json``
beside this module. It names the two questionnaires of the paper (§8.1):

- ``INTENT``: do the clips match what the videographer intended? The clips show the
  intended screen position of the target as a thin cross (``overlay: intended-cross``).
- ``AESTHETICS``: which clip frames the objects aesthetically more pleasingly? The clips
  are unmodified (``overlay: none``).

Both show the same comparisons (items): one clip of the reference method (``ours``) and one
of a baseline (``ang`` or ``lookat``) of the same participant-designed shot, plus stills of
the camera targets. Answers are 1..5 with the paper's five labels, 1 = "shot on the left
side frames the objects much more pleasing".

This module is the model only (dataclasses, schema validation, reading and writing, the
media layout of an item folder); :func:`studykit.study.build.build_survey` builds a
definition from a clip selection and its rendered media.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from studykit._atomic import atomic_write_text
from studykit.errors import SurveyError

__all__ = [
    "QUESTIONNAIRES",
    "ANSWER_LABELS",
    "SCHEMA_PATH",
    "Item",
    "Questionnaire",
    "StudyDefinition",
    "schema",
    "validate_definition",
    "definition_from_dict",
    "load_definition",
    "missing_media",
    "save_definition",
    "clip_path",
    "target_path",
    "item_id_for",
    "item_meta",
    "ITEM_META",
]

QUESTIONNAIRES = ("INTENT", "AESTHETICS")

#: The five answers of the paper (§8.1), answer 1 first.
ANSWER_LABELS = (
    "shot on the left side frames the objects much more pleasing",
    "shot on the left side frames the objects more pleasing",
    "both frame the scene the same",
    "shot on the right side frames the objects more pleasing",
    "shot on the right side frames the objects much more pleasing",
)

SCHEMA_PATH = Path(__file__).with_name("study-definition.schema.json")

#: File in each item folder of the media naming the comparison it holds.
ITEM_META = "item.json"
_CLIP_SUFFIX = ".mp4"
_TARGET_SUFFIX = ".png"


@lru_cache(maxsize=1)
def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a study definition."""
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


@dataclasses.dataclass(frozen=True)
class Item:
    """One comparison: ``clips`` maps the reference method and ``baseline`` to clip paths
    (relative to the definition's folder); ``targets`` are target stills."""

    id: str
    shot_id: str
    designer: str | None
    baseline: str
    clips: Mapping[str, str]
    targets: tuple[str, ...]
    discrepancy: float | None = None
    rank: int | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "id": self.id,
            "shot_id": self.shot_id,
            "designer": self.designer,
            "baseline": self.baseline,
            "clips": dict(self.clips),
            "targets": list(self.targets),
        }
        if self.discrepancy is not None:
            d["discrepancy"] = self.discrepancy
        if self.rank is not None:
            d["rank"] = self.rank
        return d


@dataclasses.dataclass(frozen=True)
class Questionnaire:
    id: str
    title: str
    instructions: str
    question: str
    answer_labels: tuple[str, ...]
    overlay: str
    items: tuple[Item, ...]

    def item(self, item_id: str) -> Item | None:
        """The item with id ``item_id``, or None."""
        for item in self.items:
            if item.id == item_id:
                return item
        return None

    @property
    def item_ids(self) -> list[str]:
        return [item.id for item in self.items]

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "title": self.title,
            "instructions": self.instructions,
            "question": self.question,
            "answer_labels": list(self.answer_labels),
            "overlay": self.overlay,
            "items": [item.to_dict() for item in self.items],
        }


@dataclasses.dataclass(frozen=True)
class StudyDefinition:
    """A validated study definition. ``root`` is the folder media paths are relative to."""

    title: str
    study_seed: int
    reference_method: str
    consent_paragraphs: tuple[str, ...]
    agree_label: str
    questionnaires: tuple[Questionnaire, ...]
    shuffle_items: bool = True
    assignment: str = "balanced"
    min_age: int = 18
    root: Path = Path(".")

    def questionnaire(self, questionnaire_id: str) -> Questionnaire | None:
        for q in self.questionnaires:
            if q.id == questionnaire_id:
                return q
        return None

    @property
    def questionnaire_ids(self) -> list[str]:
        return [q.id for q in self.questionnaires]

    def media_file(self, relative: str) -> Path:
        """Absolute path of a media path of this definition."""
        return (self.root / relative).resolve()

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": 1,
            "title": self.title,
            "study_seed": self.study_seed,
            "reference_method": self.reference_method,
            "shuffle_items": self.shuffle_items,
            "assignment": self.assignment,
            "min_age": self.min_age,
            "consent": {"paragraphs": list(self.consent_paragraphs), "agree_label": self.agree_label},
            "questionnaires": [q.to_dict() for q in self.questionnaires],
        }

    @property
    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the definition (the response database records
        it, so that answers are never mixed across changed definitions)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
        return hashlib.sha256(text.encode("ascii")).hexdigest()


def _json_path(path: Sequence[Any]) -> str:
    out = "$"
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


#: Optional format checkers jsonschema imports when they are installed. rfc3987_syntax alone
#: builds a grammar for seconds of CPU at import (measured: 3-5 s; it made every survey
#: server start take that long). The definition schema has no "format" keyword, so none of
#: them is needed here.
_FORMAT_MODULES = ("rfc3987_syntax", "rfc3987", "rfc3986_validator", "rfc3339_validator", "isoduration",
                   "uri_template", "webcolors", "jsonpointer", "fqdn", "idna")


def _jsonschema():
    """The jsonschema module, imported without its optional format checkers if this
    process has not imported it yet (they stay importable for anyone else afterwards)."""
    if "jsonschema" not in sys.modules:
        blocked = [name for name in _FORMAT_MODULES if name not in sys.modules]
        sys.modules.update(dict.fromkeys(blocked))  # None: "import x" raises ImportError
        try:
            import jsonschema  # noqa: F401 - cached in sys.modules for the return below
        finally:
            for name in blocked:
                if sys.modules.get(name, ...) is None:
                    del sys.modules[name]
    return sys.modules["jsonschema"]


def validate_definition(data: Any, origin: str = "study definition") -> None:
    """Check ``data`` against the schema and the rules a schema cannot express.

    Raises :class:`SurveyError` listing every problem with its JSON path.
    """
    validator = _jsonschema().Draft202012Validator(schema())
    problems = [
        f"{_json_path(err.absolute_path)}: {err.message}"
        for err in sorted(validator.iter_errors(data), key=lambda e: list(map(str, e.absolute_path)))
    ]
    if not problems:
        problems = _semantic_problems(data)
    if problems:
        shown = problems[:20]
        more = f"\n  ... and {len(problems) - 20} more" if len(problems) > 20 else ""
        raise SurveyError(f"{origin}: {len(problems)} problem(s):\n  - " + "\n  - ".join(shown) + more)


def _semantic_problems(data: Mapping[str, Any]) -> list[str]:
    problems: list[str] = []
    reference = data["reference_method"]
    seen_questionnaires: set[str] = set()
    comparison: dict[str, tuple[str, str]] = {}
    for qi, q in enumerate(data["questionnaires"]):
        where_q = f"$.questionnaires[{qi}]"
        if q["id"] in seen_questionnaires:
            problems.append(f"{where_q}.id: questionnaire {q['id']!r} appears twice")
        seen_questionnaires.add(q["id"])
        ids: set[str] = set()
        for ii, item in enumerate(q["items"]):
            where = f"{where_q}.items[{ii}]"
            if item["id"] in ids:
                problems.append(f"{where}.id: item id {item['id']!r} appears twice in {q['id']}")
            ids.add(item["id"])
            if item["baseline"] == reference:
                problems.append(f"{where}.baseline: must differ from reference_method {reference!r}")
            expected = {reference, item["baseline"]}
            if set(item["clips"]) != expected:
                problems.append(
                    f"{where}.clips: must have exactly the keys {sorted(expected)}, got {sorted(item['clips'])}"
                )
            pair = (item["shot_id"], item["baseline"])
            if comparison.setdefault(item["id"], pair) != pair:
                problems.append(
                    f"{where}: item id {item['id']!r} names shot {pair[0]!r} vs {pair[1]!r} here but "
                    f"shot {comparison[item['id']][0]!r} vs {comparison[item['id']][1]!r} in another "
                    "questionnaire; an item id must always name the same comparison"
                )
    return problems


def definition_from_dict(data: Any, root: str | os.PathLike[str] = ".", origin: str = "study definition") -> StudyDefinition:
    """Validate ``data`` and build a :class:`StudyDefinition` with media relative to ``root``."""
    validate_definition(data, origin)
    questionnaires = tuple(
        Questionnaire(
            id=q["id"],
            title=q["title"],
            instructions=q["instructions"],
            question=q["question"],
            answer_labels=tuple(q["answer_labels"]),
            overlay=q["overlay"],
            items=tuple(
                Item(
                    id=it["id"],
                    shot_id=it["shot_id"],
                    designer=it["designer"],
                    baseline=it["baseline"],
                    clips=dict(it["clips"]),
                    targets=tuple(it["targets"]),
                    discrepancy=float(it["discrepancy"]) if "discrepancy" in it else None,
                    rank=int(it["rank"]) if "rank" in it else None,
                )
                for it in q["items"]
            ),
        )
        for q in data["questionnaires"]
    )
    return StudyDefinition(
        title=data["title"],
        study_seed=int(data["study_seed"]),
        reference_method=data["reference_method"],
        consent_paragraphs=tuple(data["consent"]["paragraphs"]),
        agree_label=data["consent"]["agree_label"],
        questionnaires=questionnaires,
        shuffle_items=bool(data.get("shuffle_items", True)),
        assignment=data.get("assignment", "balanced"),
        min_age=int(data.get("min_age", 18)),
        root=Path(root).resolve(),
    )


def _parse_json(text: str, path: Path) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SurveyError(f"{path}: line {exc.lineno} column {exc.colno}: not valid JSON ({exc.msg})") from None


def _parse_yaml(text: str, path: Path) -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1} column {mark.column + 1}: " if mark is not None else ""
        raise SurveyError(f"{path}: {where}not valid YAML ({getattr(exc, 'problem', exc)})") from None


#: The one registry of definition file parsers, by file suffix.
_PARSERS: dict[str, Callable[[str, Path], Any]] = {".json": _parse_json, ".yaml": _parse_yaml, ".yml": _parse_yaml}


def missing_media(definition: StudyDefinition) -> list[str]:
    """Media paths of ``definition`` that are not files."""
    missing = []
    for q in definition.questionnaires:
        for item in q.items:
            for rel in [*item.clips.values(), *item.targets]:
                if not definition.media_file(rel).is_file() and rel not in missing:
                    missing.append(rel)
    return missing


def load_definition(path: str | os.PathLike[str], check_media: bool = True) -> StudyDefinition:
    """Read and validate a study definition file (``.json``, ``.yaml`` or ``.yml``).

    With ``check_media`` every clip and target still must exist (relative to the file's
    folder). Raises :class:`SurveyError` naming the file, the JSON path and what was expected.
    """
    path = Path(path)
    parser = _PARSERS.get(path.suffix.lower())
    if parser is None:
        raise SurveyError(f"{path}: unknown study definition format {path.suffix!r}; expected one of {sorted(_PARSERS)}")
    if not path.is_file():
        raise SurveyError(f"{path}: study definition not found; create it with `studykit survey build`")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SurveyError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    definition = definition_from_dict(parser(text, path), root=path.parent, origin=str(path))
    if check_media:
        missing = missing_media(definition)
        if missing:
            raise SurveyError(
                f"{path}: {len(missing)} media file(s) missing under {definition.root}: {missing[:5]}"
                + (" ..." if len(missing) > 5 else "")
                + "; render them with studykit.study.render_items or fix the paths"
            )
    return definition


def save_definition(definition: StudyDefinition, path: str | os.PathLike[str]) -> Path:
    """Write ``definition`` as JSON (atomically); returns the path."""
    data = definition.to_dict()
    validate_definition(data, str(path))
    return atomic_write_text(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n",
                             make_dirs=False, error=SurveyError)


def item_id_for(baseline: str, rank: int) -> str:
    """The item id of the comparison of rank ``rank`` against ``baseline``: ``ang-01``."""
    return f"{baseline}-{int(rank):02d}"


def clip_path(item_id: str, method: str, questionnaire: str) -> str:
    """Media-folder-relative path of the clip of ``method`` for ``questionnaire``."""
    return f"{item_id}/{method}-{questionnaire.lower()}{_CLIP_SUFFIX}"


def target_path(item_id: str, index: int) -> str:
    """Media-folder-relative path of target still ``index`` of an item."""
    return f"{item_id}/target-{int(index)}{_TARGET_SUFFIX}"


def item_meta(shot_id: str, participant: str | None, baseline: str, reference: str) -> dict[str, Any]:
    """What an item folder of the media holds (written by render_items as ``item.json``)."""
    return {"shot_id": shot_id, "participant": participant or "", "baseline": baseline, "reference": reference}

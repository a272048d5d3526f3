"""The survey's request bodies as pydantic models, and reading them from a request.

Every body is a model with ``extra="forbid"``: an unknown field is refused, never ignored.
The field validators raise :class:`ValueError` with the message a participant or client
sees (pydantic wraps it); :func:`problem` turns a :class:`pydantic.ValidationError` into
one such message. Bodies are read by :func:`read_json` and :func:`read_form`, which also
give the status codes the app promises: 415 for the wrong content type, 400 for a body that
is not UTF-8 JSON or a urlencoded form, 422 for values of the wrong type or out of range.

The JSON models appear in the app's OpenAPI document (``app.openapi()``), which is how the
tests fuzz every route with schemathesis.
"""

from __future__ import annotations

import json
import re
import unicodedata
import urllib.parse
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from studykit.errors import SurveyRequestError

__all__ = [
    "GENDERS",
    "EXPERIENCE",
    "MAX_AGE",
    "MAX_GENDER_TEXT",
    "clean_gender",
    "clean_age",
    "clean_experience",
    "clean_answer",
    "NewParticipant",
    "Demographics",
    "Answer",
    "StartForm",
    "DemographicsForm",
    "AnswerForm",
    "problem",
    "validate",
    "read_json",
    "read_form",
    "parse_form",
]

#: Gender choices offered; anything else is a self-description (free text, ≤ 64 chars).
GENDERS = ("female", "male", "non-binary", "prefer not to say")
#: Photo/video experience (paper §8.1): job, hobby, none; with the wording shown.
EXPERIENCE = {
    "professional": "I work in a photography- or videography-related job",
    "hobby": "I take photos or videos as a hobby",
    "none": "I have no experience in photography or videography",
}
MAX_AGE = 120
MAX_GENDER_TEXT = 64
_MAX_FORM_FIELDS = 20


# ---------------------------------------------------------------------- value rules


def clean_gender(value: Any) -> str:
    """A validated gender answer: one of :data:`GENDERS` or a short self-description."""
    if not isinstance(value, str):
        raise ValueError(f"gender must be text, got {type(value).__name__}")
    text = unicodedata.normalize("NFC", value).strip()
    if not text:
        raise ValueError(f"gender: choose one of {list(GENDERS)} or describe yourself")
    if len(text) > MAX_GENDER_TEXT:
        raise ValueError(f"gender: at most {MAX_GENDER_TEXT} characters, got {len(text)}")
    if any(unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn") for ch in text):
        raise ValueError("gender: control or invisible characters are not allowed")
    # Cells starting with these run as formulas when the export is opened in a spreadsheet.
    if text[0] in "=+-@":
        raise ValueError("gender: may not start with =, +, - or @")
    return text


def clean_age(value: Any, min_age: int) -> int:
    """Whole years in ``[min_age, MAX_AGE]``, from a JSON integer or form text of ASCII digits."""
    if isinstance(value, str):
        value = value.strip()
        # [0-9], not str.isdigit(): that accepts "²" and other digits int() refuses.
        if not re.fullmatch(r"[0-9]{1,3}", value):
            raise ValueError(f"age must be a whole number of years between {min_age} and {MAX_AGE}")
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"age must be a whole number of years, got {type(value).__name__}")
    if not min_age <= value <= MAX_AGE:
        raise ValueError(f"age must be between {min_age} and {MAX_AGE} years, got {value}")
    return value


def clean_experience(value: Any) -> str:
    """One of the keys of :data:`EXPERIENCE` (any other value, of any type, is refused)."""
    # isinstance first: `[] in dict` raises TypeError (unhashable), which was a 500.
    if not isinstance(value, str) or value not in EXPERIENCE:
        shown = value[:40] if isinstance(value, str) else type(value).__name__
        raise ValueError(f"experience must be one of {list(EXPERIENCE)}, got {shown!r}")
    return value


def clean_answer(value: Any, *, text: bool) -> int:
    """An answer 1..5: a JSON integer, or (``text=True``, forms) the text of one digit."""
    if text:
        if not isinstance(value, str) or not re.fullmatch(r"[1-5]", value.strip()):
            raise ValueError("please choose one of the five answers")
        return int(value)
    if isinstance(value, str):
        raise ValueError("answer must be a JSON integer 1..5, not a string")
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"answer must be an integer 1..5, got {type(value).__name__}")
    if not 1 <= value <= 5:
        raise ValueError(f"answer must be between 1 and 5, got {value}")
    return value


def _min_age(info: ValidationInfo) -> int:
    context = info.context or {}
    return int(context.get("min_age", 18))


class _Body(BaseModel):
    # validate_default: a missing field gets its rule's message ("please tick the consent box").
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# ---------------------------------------------------------------------- JSON bodies


class Demographics(_Body):
    """``POST /api/p/<token>/demographics``: all three answers about the participant."""

    age: int = Field(ge=0, le=MAX_AGE, description="whole years; at least the study's min_age")
    gender: str = Field(max_length=MAX_GENDER_TEXT, description=f"one of {list(GENDERS)} or a self-description")
    experience: str = Field(description=f"one of {list(EXPERIENCE)}")

    @field_validator("age", mode="before")
    @classmethod
    def _age(cls, value: Any, info: ValidationInfo) -> int:
        if isinstance(value, str):
            raise ValueError("age must be a JSON integer, not a string")
        return clean_age(value, _min_age(info))

    _gender = field_validator("gender", mode="before")(lambda cls, v: clean_gender(v))
    _experience = field_validator("experience", mode="before")(lambda cls, v: clean_experience(v))

    def values(self) -> tuple[int, str, str]:
        return self.age, self.gender, self.experience


class NewParticipant(_Body):
    """``POST /api/participants``: consent, optionally a questionnaire and the demographics
    (all three or none; without them they are sent later)."""

    consent: bool = Field(description="must be true")
    questionnaire: str | None = Field(default=None, max_length=64, description="a questionnaire id; default balanced")
    age: int | None = Field(default=None, ge=0, le=MAX_AGE)
    gender: str | None = Field(default=None, max_length=MAX_GENDER_TEXT)
    experience: str | None = None

    @field_validator("consent", mode="before")
    @classmethod
    def _consent(cls, value: Any) -> bool:
        if value is not True:
            raise ValueError("consent must be true to take part")
        return True

    @field_validator("questionnaire", mode="before")
    @classmethod
    def _questionnaire(cls, value: Any) -> str | None:
        if value is not None and not isinstance(value, str):
            raise ValueError("questionnaire must be a string or absent")
        return value

    @field_validator("age", mode="before")
    @classmethod
    def _age(cls, value: Any, info: ValidationInfo) -> int | None:
        if value is None:
            return None
        if isinstance(value, str):
            raise ValueError("age must be a JSON integer, not a string")
        return clean_age(value, _min_age(info))

    _gender = field_validator("gender", mode="before")(lambda cls, v: None if v is None else clean_gender(v))
    _experience = field_validator("experience", mode="before")(lambda cls, v: None if v is None else clean_experience(v))

    @model_validator(mode="after")
    def _all_or_none(self) -> "NewParticipant":
        given = [v is not None for v in (self.age, self.gender, self.experience)]
        if any(given) and not all(given):
            raise ValueError("give all of age, gender and experience, or none (then send them later)")
        return self

    def demographics(self) -> tuple[int, str, str] | None:
        if self.age is None or self.gender is None or self.experience is None:
            return None
        return self.age, self.gender, self.experience


class Answer(_Body):
    """``POST /api/p/<token>/answers/<item>``: the answer 1..5 (1 = left much more pleasing)."""

    answer: int = Field(ge=1, le=5)

    _answer = field_validator("answer", mode="before")(lambda cls, v: clean_answer(v, text=False))


# ---------------------------------------------------------------------- HTML forms


class StartForm(_Body):
    """``POST /start`` (the consent page)."""

    consent: str = ""
    q: str = ""

    @field_validator("consent")
    @classmethod
    def _consent(cls, value: str) -> str:
        if value != "yes":
            raise ValueError("please tick the consent box to take part")
        return value


class DemographicsForm(_Body):
    """``POST /p/<token>/demographics``: radio choices and text as the browser sends them."""

    age: str = ""
    gender: str = ""
    gender_text: str = ""
    experience: str = ""

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo) -> "DemographicsForm":
        self.values(_min_age(info))
        return self

    def values(self, min_age: int) -> tuple[int, str, str]:
        """``(age, gender, experience)``; ValueError with the participant's message."""
        age = clean_age(self.age, min_age)
        if self.gender == "self":
            gender = clean_gender(self.gender_text)
        else:
            gender = clean_gender(self.gender)
            if gender not in GENDERS:
                raise ValueError(f"gender must be one of {list(GENDERS)} or a self-description")
        return age, gender, clean_experience(self.experience)


class AnswerForm(_Body):
    """``POST /p/<token>/item/<item>``: the chosen radio button."""

    answer: str = ""

    _answer = field_validator("answer")(lambda cls, v: (clean_answer(v, text=True), v)[1])


# ---------------------------------------------------------------------- reading bodies


def problem(exc: ValidationError, model: type[BaseModel]) -> str:
    """One message for a validation error: unknown and missing fields first, then the
    first rule that failed, in the words of the rule."""
    errors = exc.errors(include_url=False)
    extra = [str(e["loc"][-1])[:40] for e in errors if e["type"] == "extra_forbidden" and e["loc"]]
    if extra:
        return f"unexpected field(s) {extra[:5]}; expected {sorted(model.model_fields)}"
    missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing" and e["loc"]]
    if missing:
        return f"missing field(s) {missing}"
    first = errors[0]
    error = (first.get("ctx") or {}).get("error")
    if isinstance(error, ValueError):
        return str(error)
    where = ".".join(map(str, first.get("loc", ()))) or "body"
    return f"{where}: {first.get('msg')}"


def validate(model: type[BaseModel], data: dict[str, Any], context: dict[str, Any] | None = None):
    """``model`` validated from ``data``; a 422 with :func:`problem`'s message if not valid."""
    try:
        return model.model_validate(data, context=context or {})
    except ValidationError as exc:
        raise SurveyRequestError(422, problem(exc, model)) from None


def _media_type(content_type: str) -> str:
    return content_type.split(";")[0].strip().lower()


def _no_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def read_json(body: bytes, content_type: str, model: type[BaseModel], context: dict[str, Any] | None = None):
    """``model`` validated from a JSON object body (415/400/422 as promised above)."""
    if _media_type(content_type) != "application/json":
        raise SurveyRequestError(415, "expected a JSON body (Content-Type: application/json)")
    try:
        data = json.loads(body.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise SurveyRequestError(400, "the body is not valid UTF-8 JSON") from None
    if not isinstance(data, dict):
        raise SurveyRequestError(422, f"expected a JSON object, got {type(data).__name__}")
    return validate(model, data, context)


def parse_form(body: bytes, content_type: str, model: type[BaseModel]) -> dict[str, str]:
    """A urlencoded form body as {field: value}; unknown or repeated fields are refused."""
    if _media_type(content_type) != "application/x-www-form-urlencoded":
        raise SurveyRequestError(415, "expected a form (application/x-www-form-urlencoded)")
    try:
        text = body.decode("utf-8")
        pairs = urllib.parse.parse_qsl(text, keep_blank_values=True, strict_parsing=bool(text),
                                       max_num_fields=_MAX_FORM_FIELDS)
    except (UnicodeDecodeError, ValueError):
        raise SurveyRequestError(400, "the form could not be read (not UTF-8 urlencoded)") from None
    out: dict[str, str] = {}
    for key, value in pairs:
        if key not in model.model_fields:
            raise SurveyRequestError(422, f"unexpected form field {key[:40]!r}; expected {sorted(model.model_fields)}")
        if key in out:
            raise SurveyRequestError(422, f"form field {key!r} given twice")
        out[key] = value
    return out


def read_form(body: bytes, content_type: str, model: type[BaseModel], context: dict[str, Any] | None = None):
    """``model`` validated from a urlencoded form body."""
    return validate(model, parse_form(body, content_type, model), context)

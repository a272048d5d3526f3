"""The survey's participant-facing logic, independent of HTTP.

:class:`Survey` resolves participants (opaque tokens), their items in the order they see
them, the left/right placement, and stores answers; :class:`SignupLimit` bounds how fast and
how many participants can be created. Refusals are :class:`SurveyRequestError` with the
HTTP status the web layer sends.

Items appear in URLs under opaque ids (:func:`studykit.study.placement.item_url_id`), never
under the definition's item ids (``lookat-01`` names the baseline); the store and the
export keep the real ids.
"""

from __future__ import annotations

import functools
import re
import secrets
import threading
import time

from studykit.errors import SurveyError, SurveyRequestError

from ..definition import Item, StudyDefinition
from ..placement import item_order, item_url_id, participant_seed, placement
from ..storage import AnswerResult, Participant, ResponseStore

__all__ = ["TOKEN_RE", "new_token", "SignupLimit", "Survey"]

TOKEN_RE = re.compile(r"^[A-Za-z0-9_-]{16,64}$")


def new_token() -> str:
    """An opaque participant token (144 random bits, URL-safe), starting with a letter or
    digit so that no spreadsheet reads the exported cell as a formula, and never with the
    analysis' ``SIM-`` prefix of simulated participants."""
    while True:
        token = secrets.token_urlsafe(18)
        if token[0].isalnum() and not token.startswith("SIM-"):
            return token


class SignupLimit:
    """A token bucket over all new participants together: ``burst`` sign-ups at once, then
    ``rate_per_s`` on average (refused beyond with a 429 and the seconds to wait).

    One bucket for everyone rather than one per client address: the app records no IP
    addresses (the consent text promises it), and behind a proxy or a lab's NAT many real
    participants share one address. It bounds how fast a script can fill the database;
    ``max_participants`` of :class:`Survey` bounds how far.
    """

    def __init__(self, rate_per_s: float, burst: int, clock=time.monotonic):
        if not rate_per_s > 0 or burst < 1:
            raise SurveyError(f"sign-up limit: rate_per_s must be > 0 and burst >= 1, got {rate_per_s}, {burst}")
        self.rate_per_s = float(rate_per_s)
        self.burst = int(burst)
        self._clock = clock
        self._tokens = float(burst)
        self._at = clock()
        self._lock = threading.Lock()

    def take(self) -> None:
        """Use one sign-up, or raise a 429 naming when the next is possible."""
        with self._lock:
            now = self._clock()
            self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate_per_s)
            self._at = now
            if self._tokens >= 1.0:
                self._tokens -= 1.0
                return
            wait_s = (1.0 - self._tokens) / self.rate_per_s
        raise SurveyRequestError(
            429, f"too many new participants right now; please try again in {max(1, round(wait_s))} s", back=""
        )


class Survey:
    """The study's logic for one definition and one response store.

    ``max_participants``: sign-ups beyond this many participants in the database are
    refused (403); ``signup_limit`` (or None) bounds their rate.
    """

    def __init__(self, definition: StudyDefinition, store: ResponseStore, *, max_participants: int | None = None,
                 signup_limit: SignupLimit | None = None):
        if max_participants is not None and max_participants < 1:
            raise SurveyError(f"max_participants must be at least 1 or None, got {max_participants}")
        self.definition = definition
        self.store = store
        self.max_participants = max_participants
        self.signup_limit = signup_limit
        self._by_url: dict[str, dict[str, Item]] = {}
        self._url_of: dict[str, str] = {}
        for q in definition.questionnaires:
            table = self._by_url.setdefault(q.id, {})
            for item in q.items:
                url_id = item_url_id(definition.study_seed, item.id)
                if self._url_of.setdefault(item.id, url_id) != url_id or table.get(url_id, item).id != item.id:
                    raise SurveyError(f"item {item.id!r}: its URL id {url_id} collides with another item's")
                table[url_id] = item

    # ------------------------------------------------------------------ participants

    def _new(self, questionnaire: str | None):
        ids = self.definition.questionnaire_ids
        if questionnaire is not None and questionnaire not in ids:
            raise SurveyRequestError(404, f"unknown questionnaire {str(questionnaire)[:40]!r}; this study has {ids}")
        if self.signup_limit is not None:
            self.signup_limit.take()
        seed = self.definition.study_seed
        return new_token(), questionnaire or ids, (lambda t: participant_seed(seed, t))

    def _created(self, participant: Participant | None) -> Participant:
        if participant is None:
            raise SurveyRequestError(403, f"this study is not taking new participants (it has {self.max_participants})",
                                     back=None)
        return participant

    def new_participant(self, questionnaire: str | None, demographics=None) -> Participant:
        """A new participant (balanced over the questionnaires unless one is asked for),
        created in one transaction together with ``demographics`` if given."""
        return self._created(self.store.create_participant(*self._new(questionnaire), demographics=demographics,
                                                           max_participants=self.max_participants))

    async def anew_participant(self, questionnaire: str | None, demographics=None) -> Participant:
        """:meth:`new_participant` without blocking the event loop."""
        return self._created(await self.store.acreate_participant(*self._new(questionnaire), demographics=demographics,
                                                                  max_participants=self.max_participants))

    def participant(self, token: str) -> Participant:
        found = self.store.participant(token) if TOKEN_RE.fullmatch(token or "") else None
        if found is None:
            raise SurveyRequestError(404, "unknown participant link; start the study from its first page", back="")
        return found

    async def aset_demographics(self, p: Participant, values: tuple[int, str, str]) -> None:
        """Store the demographics; 409 once the participant has answered an item."""
        if not await self.store.aset_demographics(p.token, *values):
            raise SurveyRequestError(
                409, "the answers about yourself are final once the first video pair is answered",
                back=f"/p/{p.token}")

    # ------------------------------------------------------------------ items

    def url_id(self, item: Item) -> str:
        """The opaque id of ``item`` in URLs."""
        return self._url_of[item.id]

    def url_ids(self) -> dict[str, str]:
        """{URL id: item id} of every item (for API clients that simulate participants)."""
        return {url: item_id for item_id, url in self._url_of.items()}

    def items(self, p: Participant) -> list[Item]:
        """The participant's items in the order they see them."""
        return list(self._items(p.placement_seed, p.questionnaire))

    @functools.lru_cache(maxsize=8192)  # noqa: B019 - one Survey per server, bounded
    def _items(self, seed: int, questionnaire: str) -> tuple[Item, ...]:
        q = self.definition.questionnaire(questionnaire)
        if q is None:
            raise SurveyRequestError(404, f"questionnaire {questionnaire!r} is not in this study definition")
        return tuple(q.item(i) for i in item_order(seed, q.item_ids, self.definition.shuffle_items))

    def item(self, p: Participant, url_id: str) -> Item:
        """The participant's item with URL id ``url_id`` (404 for any other text)."""
        found = self._by_url.get(p.questionnaire, {}).get(url_id)
        if found is None:
            raise SurveyRequestError(404, f"unknown item {url_id[:64]!r} for questionnaire {p.questionnaire}")
        return found

    def sides(self, p: Participant, item: Item) -> tuple[str, str]:
        """``(left_method, right_method)`` of ``item`` for ``p`` (from the recorded seed)."""
        return placement(p.placement_seed, item.id, self.definition.reference_method, item.baseline)

    def next_step(self, p: Participant) -> tuple[str, Item | None]:
        """``('demographics', None)``, ``('item', item)`` or ``('done', None)``."""
        if not p.has_demographics:
            return "demographics", None
        answered = self.store.answers_of(p.token)
        for item in self.items(p):
            if item.id not in answered:
                return "item", item
        return "done", None

    def progress(self, p: Participant) -> tuple[int, int]:
        return len(self.store.answers_of(p.token)), len(self.items(p))

    # ------------------------------------------------------------------ answers

    def _checked(self, result: AnswerResult, item: Item, answered: int, total: int):
        if result.status == "conflict":
            raise SurveyRequestError(
                409, f"this video pair was already answered with {result.answer}; the first answer is kept")
        return result, answered, total

    def answer(self, p: Participant, item: Item, answer: int):
        """Store ``answer``; ``(AnswerResult, answered so far, items)``; 409 on a conflict."""
        left, right = self.sides(p, item)
        total = len(self.items(p))
        result, answered = self.store.record_answer(p, item.id, item.shot_id, left, right, answer, n_items=total)
        return self._checked(result, item, answered, total)

    async def aanswer(self, p: Participant, item: Item, answer: int):
        """:meth:`answer` without blocking the event loop (the write goes to the writer thread)."""
        left, right = self.sides(p, item)
        total = len(self.items(p))
        result, answered = await self.store.arecord_answer(p, item.id, item.shot_id, left, right, answer,
                                                          n_items=total)
        return self._checked(result, item, answered, total)

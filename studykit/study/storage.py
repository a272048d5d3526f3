"""SQLite storage of the survey's participants and answers.

One database file per study, in WAL mode so that readers (the export) never block the
participants' writes. Every answer is its own transaction, committed before the server
acknowledges it (``synchronous=FULL`` by default, so an acknowledged answer also survives
a power cut, not only a killed server process). ``UNIQUE(participant, item)`` makes
resubmission idempotent: the first answer to an item is kept; resubmitting the same answer
is acknowledged again, a different one is refused.

Only parameterised queries are used. Tables:

- ``meta``: the digest of the study definition the database belongs to;
- ``participants``: opaque token, questionnaire, placement seed, demographics, times;
- ``views``: when each item was first shown to a participant (``started_at`` of the export);
- ``answers``: one row per answer with the methods shown left and right.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import datetime as _dt
import os
import queue
import sqlite3
import threading
from collections.abc import Sequence
from pathlib import Path

from studykit.errors import SurveyError

__all__ = ["BALANCE_WINDOW_S", "utc_now", "Participant", "AnswerResult", "ResponseStore", "export_rows"]

#: A participant without any answer counts for the questionnaire balancing only this long
#: after sign-up (s): long enough for someone still reading the consent page or the first
#: videos, short enough that sign-ups which never answered (a closed tab, a retry after a
#: crash during sign-up, a bot) stop skewing the balance.
BALANCE_WINDOW_S = 30 * 60


_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS participants (
    token TEXT PRIMARY KEY,
    questionnaire TEXT NOT NULL,
    placement_seed INTEGER NOT NULL,
    created_at TEXT NOT NULL,
    age INTEGER CHECK (age IS NULL OR (age >= 0 AND age <= 130)),
    gender TEXT CHECK (gender IS NULL OR length(gender) <= 64),
    experience TEXT CHECK (experience IS NULL OR experience IN ('professional', 'hobby', 'none')),
    demographics_at TEXT,
    finished_at TEXT
);
CREATE TABLE IF NOT EXISTS views (
    participant TEXT NOT NULL REFERENCES participants(token),
    item TEXT NOT NULL,
    shown_at TEXT NOT NULL,
    PRIMARY KEY (participant, item)
);
CREATE TABLE IF NOT EXISTS answers (
    id INTEGER PRIMARY KEY,
    participant TEXT NOT NULL REFERENCES participants(token),
    questionnaire TEXT NOT NULL,
    item TEXT NOT NULL,
    shot_id TEXT NOT NULL,
    left_method TEXT NOT NULL,
    right_method TEXT NOT NULL,
    answer INTEGER NOT NULL CHECK (answer BETWEEN 1 AND 5),
    started_at TEXT NOT NULL,
    answered_at TEXT NOT NULL,
    UNIQUE (participant, item)
);
CREATE INDEX IF NOT EXISTS participants_questionnaire ON participants(questionnaire);
"""

_SYNCHRONOUS = ("OFF", "NORMAL", "FULL", "EXTRA")


def utc_now() -> str:
    """The current time as ISO 8601 UTC text with microseconds: ``2026-05-04T13:02:11.123456Z``."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


@dataclasses.dataclass(frozen=True)
class Participant:
    token: str
    questionnaire: str
    placement_seed: int
    created_at: str
    age: int | None
    gender: str | None
    experience: str | None
    demographics_at: str | None
    finished_at: str | None

    @property
    def has_demographics(self) -> bool:
        return self.demographics_at is not None


@dataclasses.dataclass(frozen=True)
class AnswerResult:
    """Outcome of :meth:`ResponseStore.record_answer`: ``status`` is ``recorded`` (new),
    ``unchanged`` (the same answer again) or ``conflict`` (a different answer was already
    recorded; ``answer`` is the kept one)."""

    status: str
    answer: int
    answered_at: str


class _Writer:
    """The one thread that writes to the database, committing in groups.

    Jobs ``fn(con, *args)`` queue up; the writer takes every job waiting (up to
    ``max_batch``), runs each inside its own SAVEPOINT of one transaction, COMMITs, and only
    then hands the results to the callers. So every answer is committed before it is
    acknowledged, but one fsync covers all answers that arrived during the previous commit:
    throughput grows with load instead of queueing on a lock (measured in
    ``benchmarks.survey``). A job that fails rolls back its savepoint only.
    """

    _STOP = object()

    def __init__(self, connect, max_batch: int = 256):
        self._connect = connect
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._max_batch = max_batch
        self._thread = threading.Thread(target=self._run, name="studykit-survey-writer", daemon=True)
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._thread.start()
        self._started.wait()
        if self._error is not None:
            raise self._error

    def submit(self, fn, *args) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        if not self._thread.is_alive():
            future.set_exception(SurveyError("the survey database writer has stopped; restart the server"))
            return future
        self._queue.put((fn, args, future))
        return future

    def stop(self) -> None:
        if self._thread.is_alive():
            self._queue.put(self._STOP)
            self._thread.join()

    def _run(self) -> None:
        try:
            con = self._connect()
        except BaseException as exc:
            self._error = exc
            self._started.set()
            return
        self._started.set()
        try:
            while True:
                jobs = [self._queue.get()]
                while len(jobs) < self._max_batch:
                    try:
                        jobs.append(self._queue.get_nowait())
                    except queue.Empty:
                        break
                stop = any(job is self._STOP for job in jobs)
                jobs = [job for job in jobs if job is not self._STOP]
                if jobs:
                    self._commit(con, jobs)
                if stop:
                    return
        finally:
            con.close()
            self._fail_pending()

    def _fail_pending(self) -> None:
        """Nobody waits forever on a writer that has stopped (or died)."""
        while True:
            try:
                job = self._queue.get_nowait()
            except queue.Empty:
                return
            if job is not self._STOP:
                job[2].set_exception(SurveyError("the survey database writer has stopped; restart the server"))

    @staticmethod
    def _commit(con: sqlite3.Connection, jobs) -> None:
        outcomes = []
        try:
            con.execute("BEGIN IMMEDIATE")
            for fn, args, _future in jobs:
                con.execute("SAVEPOINT job")
                try:
                    outcomes.append((True, fn(con, *args)))
                    con.execute("RELEASE job")
                except Exception as exc:  # handed to the caller of this job, not the others
                    con.execute("ROLLBACK TO job")
                    con.execute("RELEASE job")
                    outcomes.append((False, exc))
            con.execute("COMMIT")
        except Exception as exc:
            if con.in_transaction:
                con.execute("ROLLBACK")
            failure = SurveyError(f"could not store the answer ({type(exc).__name__}: {exc}); please retry")
            for _fn, _args, future in jobs:
                future.set_exception(failure)
            return
        for (ok, value), (_fn, _args, future) in zip(outcomes, jobs):
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)


def _seconds_before(now: str, seconds: float) -> str:
    """``now`` (text of :func:`utc_now`) minus ``seconds``, in the same text format."""
    then = _dt.datetime.strptime(now, "%Y-%m-%dT%H:%M:%S.%fZ") - _dt.timedelta(seconds=seconds)
    return then.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _balance_counts(con, now: str) -> dict[str, int]:
    """Participants per questionnaire that count for the balancing: those who answered at
    least one item, and those who signed up within :data:`BALANCE_WINDOW_S`."""
    rows = con.execute(
        "SELECT questionnaire, count(*) FROM participants p WHERE p.created_at >= ? "
        "OR EXISTS (SELECT 1 FROM answers a WHERE a.participant = p.token) GROUP BY questionnaire",
        (_seconds_before(now, BALANCE_WINDOW_S),),
    ).fetchall()
    return {q: int(n) for q, n in rows}


def _insert_participant(con, token, questionnaire, seed, now, demographics=None, max_participants=None) -> bool:
    if max_participants is not None:
        (n,) = con.execute("SELECT count(*) FROM participants").fetchone()
        if n >= max_participants:
            return False
    if isinstance(questionnaire, str):
        chosen = questionnaire
    else:
        candidates = list(questionnaire)
        counts = _balance_counts(con, now)
        chosen = min(candidates, key=lambda q: (counts.get(q, 0), candidates.index(q)))
    age, gender, experience = demographics if demographics is not None else (None, None, None)
    con.execute(
        "INSERT INTO participants(token, questionnaire, placement_seed, created_at, age, gender, experience, "
        "demographics_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        (token, chosen, int(seed), now, age, gender, experience, now if demographics is not None else None),
    )
    return True


def _update_demographics(con, token, age, gender, experience, now) -> bool:
    # Final once the first answer is stored: every exported row of the participant carries
    # the demographics, so a later change would rewrite answers already given.
    cur = con.execute(
        "UPDATE participants SET age = ?, gender = ?, experience = ?, demographics_at = ? WHERE token = ? "
        "AND NOT EXISTS (SELECT 1 FROM answers WHERE participant = ?)",
        (age, gender, experience, now, token, token),
    )
    return cur.rowcount == 1


def _insert_view(con, token, item, now) -> str:
    con.execute("INSERT OR IGNORE INTO views(participant, item, shown_at) VALUES (?, ?, ?)", (token, item, now))
    return con.execute("SELECT shown_at FROM views WHERE participant = ? AND item = ?", (token, item)).fetchone()[0]


def _insert_answer(con, p: "Participant", item, shot_id, left, right, answer, now, n_items) -> tuple["AnswerResult", int]:
    row = con.execute(
        "SELECT answer, answered_at FROM answers WHERE participant = ? AND item = ?", (p.token, item)
    ).fetchone()
    if row is None:
        shown = con.execute("SELECT shown_at FROM views WHERE participant = ? AND item = ?", (p.token, item)).fetchone()
        started = shown[0] if shown is not None else p.created_at
        con.execute(
            "INSERT INTO answers(participant, questionnaire, item, shot_id, left_method, right_method, "
            "answer, started_at, answered_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (p.token, p.questionnaire, item, shot_id, left, right, int(answer), started, now),
        )
        result = AnswerResult("recorded", int(answer), now)
    else:
        kept = int(row[0])
        result = AnswerResult("unchanged" if kept == int(answer) else "conflict", kept, row[1])
    answered = con.execute("SELECT count(*) FROM answers WHERE participant = ?", (p.token,)).fetchone()[0]
    if n_items is not None and answered >= n_items:
        con.execute("UPDATE participants SET finished_at = ? WHERE token = ? AND finished_at IS NULL", (now, p.token))
    return result, int(answered)


class ResponseStore:
    """The response database at ``path`` for the study definition with ``digest``.

    Opening a database made for a different definition raises :class:`SurveyError` (answers
    of two definitions must never be mixed in one export). Reads use one connection per
    thread; all writes go through one writer thread that commits in groups (see
    :class:`_Writer`). Every write method returns after its transaction committed; the
    ``a``-prefixed variants are awaitable from an event loop without blocking it.
    """

    def __init__(self, path: str | os.PathLike[str], digest: str, synchronous: str = "FULL", busy_timeout_s: float = 30.0):
        self.path = Path(path)
        if synchronous.upper() not in _SYNCHRONOUS:
            raise SurveyError(f"synchronous must be one of {_SYNCHRONOUS}, got {synchronous!r}")
        self._synchronous = synchronous.upper()
        self._timeout = float(busy_timeout_s)
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._lock = threading.Lock()
        if not self.path.parent.is_dir():
            raise SurveyError(f"database {self.path}: folder {self.path.parent} does not exist")
        con = self._open()
        try:
            con.executescript(_SCHEMA)
            con.execute("INSERT OR IGNORE INTO meta(key, value) VALUES ('definition_digest', ?)", (digest,))
            stored = con.execute("SELECT value FROM meta WHERE key = 'definition_digest'").fetchone()[0]
        except sqlite3.DatabaseError as exc:
            raise SurveyError(f"database {self.path}: not a usable SQLite database ({exc})") from None
        finally:
            con.close()
        if stored != digest:
            raise SurveyError(
                f"database {self.path} holds answers to a different study definition (digest "
                f"{stored[:12]}…, this definition {digest[:12]}…); use a new --db file for a changed definition"
            )
        self._writer = _Writer(self._open)

    def _open(self) -> sqlite3.Connection:
        try:
            con = sqlite3.connect(self.path, timeout=self._timeout, isolation_level=None, check_same_thread=False)
            con.execute("PRAGMA journal_mode=WAL")
            con.execute(f"PRAGMA synchronous={self._synchronous}")
            con.execute("PRAGMA foreign_keys=ON")
        except sqlite3.DatabaseError as exc:
            raise SurveyError(f"database {self.path}: cannot open ({exc})") from None
        con.row_factory = sqlite3.Row
        return con

    def _connection(self) -> sqlite3.Connection:
        """This thread's read connection."""
        con = getattr(self._local, "con", None)
        if con is None:
            con = self._open()
            self._local.con = con
            with self._lock:
                self._all.append(con)
        return con

    def close(self) -> None:
        """Stop the writer (after the queued writes) and close every read connection."""
        self._writer.stop()
        with self._lock:
            for con in self._all:
                con.close()
            self._all.clear()
        self._local = threading.local()

    def _write(self, fn, *args):
        return self._writer.submit(fn, *args).result()

    async def _awrite(self, fn, *args):
        import asyncio

        return await asyncio.wrap_future(self._writer.submit(fn, *args))

    # ------------------------------------------------------------------ participants

    def create_participant(self, token: str, questionnaire: str | Sequence[str], seed_for, now: str | None = None,
                           demographics: tuple[int, str, str] | None = None,
                           max_participants: int | None = None) -> Participant | None:
        """Insert a participant in one transaction; ``questionnaire`` is an id or, to
        balance, the candidate ids (the one with the fewest participants that count, see
        :func:`_balance_counts`, is taken; ties in the given order). ``seed_for(token)``
        gives the placement seed; ``demographics`` is ``(age, gender, experience)`` if
        already known. None when the database already holds ``max_participants``."""
        inserted = self._write(_insert_participant, token, questionnaire, seed_for(token), now or utc_now(),
                               demographics, max_participants)
        return self._created(token) if inserted else None

    async def acreate_participant(self, token: str, questionnaire: str | Sequence[str], seed_for,
                                  now: str | None = None, demographics: tuple[int, str, str] | None = None,
                                  max_participants: int | None = None) -> Participant | None:
        """:meth:`create_participant` for an event loop."""
        inserted = await self._awrite(_insert_participant, token, questionnaire, seed_for(token), now or utc_now(),
                                      demographics, max_participants)
        return self._created(token) if inserted else None

    def _created(self, token: str) -> Participant:
        participant = self.participant(token)
        if participant is None:
            raise SurveyError(f"database {self.path}: participant just inserted is missing")
        return participant

    def participant(self, token: str) -> Participant | None:
        row = self._connection().execute("SELECT * FROM participants WHERE token = ?", (token,)).fetchone()
        return None if row is None else Participant(**dict(row))

    def set_demographics(self, token: str, age: int, gender: str, experience: str, now: str | None = None) -> bool:
        """Store the demographics; False (nothing changed) once the participant answered an item."""
        return self._write(_update_demographics, token, age, gender, experience, now or utc_now())

    async def aset_demographics(self, token: str, age: int, gender: str, experience: str,
                                now: str | None = None) -> bool:
        """:meth:`set_demographics` for an event loop."""
        return await self._awrite(_update_demographics, token, age, gender, experience, now or utc_now())

    def participant_counts(self) -> dict[str, int]:
        """Every participant per questionnaire (also those who never answered)."""
        rows = self._connection().execute("SELECT questionnaire, count(*) FROM participants GROUP BY questionnaire")
        return {q: n for q, n in rows.fetchall()}

    def balance_counts(self, now: str | None = None) -> dict[str, int]:
        """The participants per questionnaire that the balancing counts (see :func:`_balance_counts`)."""
        return _balance_counts(self._connection(), now or utc_now())

    # ------------------------------------------------------------------ items and answers

    def record_view(self, token: str, item: str, now: str | None = None) -> str:
        """Record when ``item`` was first shown to ``token``; returns that time."""
        return self._write(_insert_view, token, item, now or utc_now())

    async def arecord_view(self, token: str, item: str, now: str | None = None) -> str:
        """:meth:`record_view` for an event loop."""
        return await self._awrite(_insert_view, token, item, now or utc_now())

    def record_answer(self, participant: Participant, item: str, shot_id: str, left_method: str, right_method: str,
                      answer: int, now: str | None = None, n_items: int | None = None) -> tuple[AnswerResult, int]:
        """Store one answer, committed before this returns; ``(result, answers so far)``.

        ``started_at`` is when the item was first shown (``views``); an answer to an item
        that was never shown (an API client) starts when the participant was created.
        With ``n_items`` the participant is marked finished once that many are answered.
        """
        return self._write(_insert_answer, participant, item, shot_id, left_method, right_method, answer,
                           now or utc_now(), n_items)

    async def arecord_answer(self, participant: Participant, item: str, shot_id: str, left_method: str,
                             right_method: str, answer: int, now: str | None = None,
                             n_items: int | None = None) -> tuple[AnswerResult, int]:
        """:meth:`record_answer` for an event loop."""
        return await self._awrite(_insert_answer, participant, item, shot_id, left_method, right_method, answer,
                                  now or utc_now(), n_items)

    def answers_of(self, token: str) -> dict[str, int]:
        rows = self._connection().execute("SELECT item, answer FROM answers WHERE participant = ?", (token,))
        return {item: int(answer) for item, answer in rows.fetchall()}

    def export_rows(self) -> list[sqlite3.Row]:
        """Every answer joined with its participant (see :func:`export_rows`)."""
        return export_rows(self.path, self._timeout)


def export_rows(path: str | os.PathLike[str], busy_timeout_s: float = 30.0) -> list[sqlite3.Row]:
    """Every answer in the database at ``path`` joined with its participant's demographics,
    columns :data:`studykit.study.export.EXPORT_COLUMNS`, ordered by questionnaire, participant, answer time, item.

    Opens the file read-only (a missing file is an error, never silently created).
    """
    path = Path(path)
    if not path.is_file():
        raise SurveyError(f"database {path}: not found; pass the --db file that `studykit survey serve` wrote")
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=busy_timeout_s)
    except sqlite3.DatabaseError as exc:
        raise SurveyError(f"database {path}: cannot open ({exc})") from None
    con.row_factory = sqlite3.Row
    try:
        return con.execute(
            "SELECT a.participant, a.questionnaire, a.item, a.shot_id, a.left_method, a.right_method, "
            "a.answer, a.started_at, a.answered_at, p.age, p.gender, p.experience, p.placement_seed "
            "FROM answers a JOIN participants p ON p.token = a.participant "
            "ORDER BY a.questionnaire, a.participant, a.answered_at, a.item"
        ).fetchall()
    except sqlite3.DatabaseError as exc:
        raise SurveyError(f"database {path}: not a survey response database ({exc})") from None
    finally:
        con.close()

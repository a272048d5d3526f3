"""SIMULATED respondents who take the survey that was built, through the survey app's own HTTP
API — so that the analysis of the example study runs on the survey's real export.

The chain: notebook 05 writes the study definition (items, clips, left/right placement seed);
:func:`answer_survey` starts the survey app (:func:`studykit.study.create_app`) in-process with
a fresh SQLite file and drives it with an HTTP test client, exactly as browsers would drive the
JSON API: each respondent consents and gives demographics (``POST /api/participants``; the app
assigns the questionnaire, the item order and the left/right placement), then for each item
fetches both clips (``GET /p/<token>/clip/<item>/left|right``, which redirect to the media;
the first 64 KB by an HTTP range, once per media URL like a browser cache) and recognises the
item and which side shows which method by their content — the viewer "watches" what the
server sends, it is never told the placement — and answers 1–5 (``POST /api/p/<token>/answers/<item>``). The admin export
(``GET /admin/export.csv``) is then what notebook 06 analyses. Tokens, items and placements are
therefore the survey's own.

How a simulated viewer answers (:func:`studykit.analysis.simulated_answer`): a latent score
``preference[questionnaire, baseline] + own shift + noise``, rounded to −2 … 2, written on the
side OURS is on. The preferences are INPUTS of the simulation, not findings; they are recorded
with every other parameter in ``respondents.json`` beside the export, and notebook 06 prints them
next to the results they produce.
"""

from __future__ import annotations

import dataclasses
import json
import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._atomic import atomic_write_text
from ..errors import SurveyError

__all__ = ["SurveyRun", "answer_survey", "PREVIEW_BYTES"]

#: Bytes of a clip the simulated viewer fetches (an HTTP range) to recognise it.
PREVIEW_BYTES = 65536


@dataclasses.dataclass(frozen=True)
class SurveyRun:
    """What :func:`answer_survey` did: the export it wrote, its answers and the parameters."""

    export: Path
    parameters_path: Path
    respondents: int
    answers: int
    parameters: dict[str, Any]


def _first_bytes(path) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(PREVIEW_BYTES)


def _pairs(definition) -> dict[str, dict[tuple[bytes, bytes], tuple[str, str]]]:
    """``{questionnaire: {(first bytes of the left clip, of the right clip): (item id, left
    method)}}`` for both placements of every item: what a viewer who has seen every clip
    recognises. A pair, not one clip: the reference clip of a shot selected for two baselines
    is the same file in both items (the app's item ids in URLs are opaque)."""
    out: dict[str, dict[tuple[bytes, bytes], tuple[str, str]]] = {}
    for q in definition.questionnaires:
        seen: dict[tuple[bytes, bytes], tuple[str, str]] = {}
        for item in q.items:
            (m1, rel1), (m2, rel2) = list(item.clips.items())
            b1, b2 = _first_bytes(definition.media_file(rel1)), _first_bytes(definition.media_file(rel2))
            seen[(b1, b2)] = (item.id, m1)
            seen[(b2, b1)] = (item.id, m2)
        out[q.id] = seen
    return out


def _preference_of(preference: Mapping[Any, float], questionnaire: str, baseline: str) -> float:
    for key in ((questionnaire, baseline), f"{questionnaire}:{baseline}", baseline):
        if key in preference:
            return float(preference[key])
    raise SurveyError(f"answer_survey: preference has no entry for baseline {baseline!r} "
                      f"(or {questionnaire}:{baseline})")


async def _drive(app, definition, admin_token, n_respondents, preference, participant_sd, answer_sd,
                 experience_share, seed, progress, concurrency: int = 24):
    import asyncio

    import httpx
    import numpy as np
    from tqdm.auto import tqdm

    from ..analysis.simulate import simulated_answer, simulated_respondent

    reference = definition.reference_method
    pairs = _pairs(definition)
    cache: dict[str, bytes] = {}  # media URL -> its first bytes (the media URLs are stable, like a browser cache)
    # one generator per respondent, and each item's noise drawn in the definition's order, so
    # that the answers do not depend on the (random) tokens, item orders or placements
    people = []
    for child in np.random.SeedSequence(seed).spawn(n_respondents):
        rng = np.random.default_rng(child)
        people.append((rng, simulated_respondent(rng, participant_sd=participant_sd, experience_share=experience_share)))

    def fetch_ok(response, what: str, ok=(200,)):
        if response.status_code not in ok:
            raise SurveyError(f"answer_survey: {what} gave {response.status_code}: {response.text[:300]}")
        return response

    async def take_part(client, rng, person, p, bar):
        questionnaire = p["questionnaire"]
        items = {it.id: it for q in definition.questionnaires if q.id == questionnaire for it in q.items}
        noise = {item_id: rng.normal(0.0, answer_sd) for item_id in items}
        for entry in p["items"]:
            url_id = entry["id"]
            shown = []
            for side in ("left", "right"):
                where = fetch_ok(await client.get(f"/p/{p['token']}/clip/{url_id}/{side}"),
                                       f"the {side} clip of {url_id}", (200, 206, 302, 303, 307))
                url = where.headers.get("location") or str(where.url)
                if url not in cache:
                    media = where if where.status_code in (200, 206) else fetch_ok(
                        await client.get(url, headers={"range": f"bytes=0-{PREVIEW_BYTES - 1}"}), f"clip {url}", (200, 206))
                    cache[url] = media.content[:PREVIEW_BYTES]
                shown.append(cache[url])
            seen = pairs[questionnaire].get((shown[0], shown[1]))
            if seen is None:
                raise SurveyError(f"answer_survey: the clips the server sent for {url_id} are no item of {questionnaire}")
            item_id, left = seen
            answer = simulated_answer(None, _preference_of(preference, questionnaire, items[item_id].baseline),
                                      person["shift"], ours_right=left != reference, noise=noise[item_id])
            fetch_ok(await client.post(f"/api/p/{p['token']}/answers/{url_id}", json={"answer": answer}),
                           f"answering {url_id}")
            bar.update(1)
        return len(p["items"])

    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://survey.local") as client:
            joined = []
            for rng, person in people:  # one after the other: the app assigns questionnaires in turn
                age = max(person["age"], definition.min_age)  # the survey takes adults only
                r = fetch_ok(await client.post("/api/participants", json={
                    "consent": True, "age": age, "gender": person["gender"], "experience": person["experience"]}),
                    "POST /api/participants", (201,))
                joined.append(r.json())
            total = sum(len(p["items"]) for p in joined)
            bar = tqdm(total=total, desc="simulated answers", unit="answer", disable=not progress)
            n_answers = 0
            for start in range(0, len(joined), concurrency):  # a few respondents at a time, like a live survey
                chunk = range(start, min(start + concurrency, len(joined)))
                done = await asyncio.gather(*(take_part(client, people[i][0], people[i][1], joined[i], bar) for i in chunk))
                n_answers += sum(done)
            bar.close()
            export = fetch_ok(await client.get("/admin/export.csv", headers={"authorization": f"Bearer {admin_token}"}),
                                    "the admin export")
    return export.text, n_answers


def answer_survey(
    definition_path: str | os.PathLike[str],
    out_folder: str | os.PathLike[str],
    n_respondents: int,
    *,
    preference: Mapping[Any, float] | None = None,
    participant_sd: float = 0.4,
    answer_sd: float = 0.9,
    experience_share: Mapping[str, float] | None = None,
    seed: int = 2021,
    progress: bool = True,
) -> SurveyRun:
    """Let ``n_respondents`` SIMULATED viewers take the survey of ``definition_path`` through
    its HTTP API and write the admin export to ``<out_folder>/responses.csv``, the simulation's
    parameters to ``<out_folder>/respondents.json`` (the answers' database is
    ``<out_folder>/responses.sqlite``, created afresh).

    ``preference``: the latent mean preference for the reference method on −2 … 2 per baseline
    (``{"ang": 0.5, "lookat": 0.8}``, the default of :func:`studykit.analysis.simulate_responses`),
    keys may also be ``"INTENT:ang"``; ``participant_sd``, ``answer_sd`` and ``experience_share``
    as there. Everything random comes from ``seed``.
    """
    import asyncio

    from .. import study
    from ..analysis.simulate import DEFAULT_PREFERENCE

    if n_respondents < 1:
        raise SurveyError(f"answer_survey: n_respondents must be >= 1, got {n_respondents}")
    definition = study.load_definition(definition_path)
    preference = dict(DEFAULT_PREFERENCE if preference is None else preference)
    out = Path(out_folder)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "responses.sqlite"
    for stale in (db, db.with_name(db.name + "-wal"), db.with_name(db.name + "-shm")):
        stale.unlink(missing_ok=True)
    token = secrets.token_urlsafe(32)  # lives only in this process, like a server's admin token
    # no sign-up rate limit: every simulated respondent arrives within seconds, from one client
    app = study.create_app(definition, db, admin_token=token, synchronous="NORMAL", signup_limit=None)
    drive = _drive(app, definition, token, n_respondents, preference, participant_sd, answer_sd, experience_share,
                   seed, progress)
    try:
        asyncio.get_running_loop()
    except RuntimeError:  # no loop here: run one
        export_text, n_answers = asyncio.run(drive)
    else:  # inside a running loop (a Jupyter kernel): run ours in a thread of its own
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1) as pool:
            export_text, n_answers = pool.submit(asyncio.run, drive).result()
    csv_path = out / "responses.csv"
    atomic_write_text(csv_path, export_text)
    parameters = {
        "simulated": True,
        "generator": "studykit.pipeline.respondents.answer_survey (SIMULATED respondents via the survey's HTTP API)",
        "definition": Path(os.path.relpath(Path(definition_path).resolve(), out.resolve())).as_posix(),
        "n_respondents": int(n_respondents),
        "answers": n_answers,
        "preference": {str(k) if not isinstance(k, tuple) else ":".join(k): float(v) for k, v in preference.items()},
        "participant_sd": float(participant_sd),
        "answer_sd": float(answer_sd),
        "experience_share": dict(experience_share) if experience_share else "paper (12 professional, 116 hobby, 390 none of 518)",
        "seed": int(seed),
    }
    params_path = out / "respondents.json"
    atomic_write_text(params_path, json.dumps(parameters, indent=2, sort_keys=True) + "\n")
    return SurveyRun(csv_path, params_path, int(n_respondents), n_answers, parameters)

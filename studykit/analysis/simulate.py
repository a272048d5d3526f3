"""SIMULATED survey respondents, for the demo notebook and for tests — never study results.

Each simulated answer comes from a latent preference for OURS on the score scale,

    latent = preference[comparison] + participant effect + answer noise,
    score  = latent rounded to the nearest of −2 … 2 (thresholds ±0.5, ±1.5),

and is written back to the 1–5 Likert answer through a random left/right placement drawn
from the participant's ``placement_seed``, exactly as the survey records it. Participant
tokens start with ``"SIM-"`` and the frame carries ``attrs["simulated"] = True``, so every
table and figure made from it says SIMULATED DATA.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from studykit.analysis.responses import (
    EXPERIENCE_LEVELS,
    QUESTIONNAIRES,
    SIMULATED_PREFIX,
    load_responses,
)
from studykit.errors import AnalysisError, StudykitWarning

__all__ = ["simulate_responses", "simulated_respondent", "simulated_answer", "DEFAULT_PREFERENCE",
           "PAPER_EXPERIENCE"]

DEFAULT_PREFERENCE: dict[str, float] = {"ang": 0.5, "lookat": 0.8}
# Shares of the paper's 518 respondents (§8.1): 12 professional, 116 hobby, 390 none.
PAPER_EXPERIENCE = {"professional": 12 / 518, "hobby": 116 / 518, "none": 390 / 518}
_PAPER_EXPERIENCE = PAPER_EXPERIENCE
_GENDERS = ("female", "male", "prefer not to say")
_GENDER_SHARE = (202 / 518, 314 / 518, 2 / 518)


def _preference_of(
    preference: Mapping[object, float], questionnaire: str, comparison: str
) -> float:
    if (questionnaire, comparison) in preference:
        return float(preference[(questionnaire, comparison)])
    if comparison in preference:
        return float(preference[comparison])
    raise AnalysisError(
        f"simulate_responses: preference has no entry for comparison {comparison!r} "
        f"(or ({questionnaire!r}, {comparison!r}))"
    )


def _shares(experience_share: Mapping[str, float] | None) -> tuple[list[str], np.ndarray]:
    share = dict(PAPER_EXPERIENCE if experience_share is None else experience_share)
    if set(share) - set(EXPERIENCE_LEVELS) or not np.isclose(sum(share.values()), 1.0):
        raise AnalysisError(
            f"simulate_responses: experience_share {share} must give probabilities summing "
            f"to 1 over {list(EXPERIENCE_LEVELS)}"
        )
    return list(share), np.array(list(share.values()), dtype=float)


def _demographics(rng: np.random.Generator, levels: list[str], probabilities: np.ndarray) -> dict:
    return {
        "age": int(np.clip(round(rng.normal(22.6, 3.2)), 17, 70)),
        "gender": str(rng.choice(_GENDERS, p=_GENDER_SHARE)),
        "experience": str(rng.choice(levels, p=probabilities)),
    }


def simulated_respondent(rng: np.random.Generator, *, participant_sd: float = 0.4,
                         experience_share: Mapping[str, float] | None = None) -> dict:
    """One SIMULATED respondent: ``shift`` (their own lean towards OURS, normal with SD
    ``participant_sd``) and demographics ``age``, ``gender``, ``experience`` (the paper's
    shares by default), drawn from ``rng`` in the same way as :func:`simulate_responses`."""
    levels, probabilities = _shares(experience_share)
    shift = float(rng.normal(0.0, participant_sd))
    return {"shift": shift, **_demographics(rng, levels, probabilities)}


def simulated_answer(rng: np.random.Generator | None, preference: float, shift: float, ours_right: bool, *,
                     answer_sd: float = 0.9, noise: float | None = None) -> int:
    """The 1–5 answer of a SIMULATED respondent to one item: the latent score
    ``preference + shift + noise`` (``noise`` drawn from N(0, ``answer_sd``) with ``rng``
    unless given) rounded to −2 … 2 (positive = OURS preferred), written on the Likert scale
    of the side OURS is on (5 = right clip much better)."""
    if noise is None:
        if rng is None:
            raise AnalysisError("simulated_answer: give rng or noise")
        noise = rng.normal(0.0, answer_sd)
    value = float(np.clip(np.rint(preference + shift + noise), -2, 2))
    return int(3 + value if ours_right else 3 - value)


def simulate_responses(
    n_participants: int = 280,
    *,
    items_per_comparison: int = 5,
    preference: Mapping[object, float] | None = None,
    comparisons: Sequence[str] | None = None,
    questionnaires: Sequence[str] = QUESTIONNAIRES,
    answers_per_participant: str = "one",
    participant_sd: float = 0.4,
    answer_sd: float = 0.9,
    experience_share: Mapping[str, float] | None = None,
    missing_rate: float = 0.0,
    seed: int = 0,
    start: str = "2026-01-01T09:00:00Z",
) -> pd.DataFrame:
    """SIMULATED responses in the layout of :func:`load_responses` (validated the same way).

    Parameters
    ----------
    n_participants
        Number of simulated respondents.
    items_per_comparison
        Items per comparison in each questionnaire (the paper: 5).
    preference
        Latent mean preference for OURS on the −2…2 score scale per comparison (baseline
        name), e.g. ``{"ang": 0.5, "lookat": 0.8}`` (default); 0 = no preference, negative =
        baseline preferred. Keys may also be ``(questionnaire, comparison)`` tuples.
    comparisons
        Baselines compared with ``ours`` (default: the plain-string keys of ``preference``).
    questionnaires
        Questionnaires to simulate (default INTENT and AESTHETICS).
    answers_per_participant
        ``"one"``: each respondent answers one questionnaire chosen at random (as in the
        paper); ``"all"``: every respondent answers every questionnaire.
    participant_sd, answer_sd
        Standard deviations of the per-participant shift and of the per-answer noise.
    experience_share
        Probabilities of ``professional``/``hobby``/``none`` (default: the paper's shares).
    missing_rate
        Probability that an answer is left empty.
    seed
        Seed of everything random; equal seeds give equal frames.
    start
        ISO 8601 UTC time of the first answer.
    """
    if n_participants < 1 or items_per_comparison < 1:
        raise AnalysisError(
            "simulate_responses: n_participants and items_per_comparison must be >= 1, got "
            f"{n_participants} and {items_per_comparison}"
        )
    if answers_per_participant not in ("one", "all"):
        raise AnalysisError(
            f"simulate_responses: answers_per_participant={answers_per_participant!r} must "
            "be 'one' or 'all'"
        )
    if not 0.0 <= missing_rate < 1.0:
        raise AnalysisError(
            f"simulate_responses: missing_rate={missing_rate!r} must lie in [0, 1)"
        )
    unknown = [q for q in questionnaires if q not in QUESTIONNAIRES]
    if unknown or not questionnaires:
        raise AnalysisError(
            f"simulate_responses: questionnaires {list(questionnaires)} must be a non-empty "
            f"subset of {list(QUESTIONNAIRES)}"
        )
    preference = dict(DEFAULT_PREFERENCE if preference is None else preference)
    if comparisons is None:
        comparisons = [k for k in preference if isinstance(k, str)]
    if not comparisons or "ours" in comparisons:
        raise AnalysisError(
            "simulate_responses: comparisons must name at least one baseline other than "
            f"'ours', got {list(comparisons)}"
        )
    levels, probabilities = _shares(experience_share)

    rng = np.random.default_rng(seed)
    clock = pd.Timestamp(start)
    clock = clock.tz_localize("UTC") if clock.tzinfo is None else clock.tz_convert("UTC")
    items = [(c, k) for c in comparisons for k in range(1, items_per_comparison + 1)]
    rows: list[dict] = []
    for index in range(n_participants):
        token = f"{SIMULATED_PREFIX}{index + 1:04d}"
        placement_seed = int(rng.integers(0, 2**31 - 1))
        placement = np.random.default_rng(placement_seed)
        shift = rng.normal(0.0, participant_sd)
        demographics = _demographics(rng, levels, probabilities)
        answered = (
            list(questionnaires) if answers_per_participant == "all"
            else [str(rng.choice(list(questionnaires)))]
        )
        for questionnaire in answered:
            for order in placement.permutation(len(items)):
                comparison, k = items[order]
                latent = (_preference_of(preference, questionnaire, comparison) + shift
                          + rng.normal(0.0, answer_sd))
                value = float(np.clip(np.rint(latent), -2, 2))
                ours_right = bool(placement.random() < 0.5)
                answer = 3 + value if ours_right else 3 - value
                duration = pd.Timedelta(milliseconds=round(1000 * rng.gamma(4.0, 6.0)))
                missing = rng.random() < missing_rate
                rows.append({
                    "participant": token,
                    "questionnaire": questionnaire,
                    "item": f"{comparison}-{k}",
                    "shot_id": f"shot-{comparison}-{k}",
                    "left_method": comparison if ours_right else "ours",
                    "right_method": "ours" if ours_right else comparison,
                    "answer": "" if missing else str(int(answer)),
                    "started_at": clock.isoformat(),
                    "answered_at": "" if missing else (clock + duration).isoformat(),
                    "placement_seed": str(placement_seed),
                    **demographics,
                })
                clock = clock + duration + pd.Timedelta(seconds=2)
    frame = pd.DataFrame(rows)
    with warnings.catch_warnings():
        # The caller asked for missing answers; the analysis will report them again.
        warnings.filterwarnings("ignore", message=".*answers are missing",
                                category=StudykitWarning)
        out = load_responses(frame, simulated=True)
    out.attrs["source"] = "simulate_responses"
    out.attrs["simulation"] = {
        "n_participants": n_participants,
        "items_per_comparison": items_per_comparison,
        "preference": {str(k): v for k, v in preference.items()},
        "answers_per_participant": answers_per_participant,
        "participant_sd": participant_sd,
        "answer_sd": answer_sd,
        "missing_rate": missing_rate,
        "seed": seed,
    }
    return out

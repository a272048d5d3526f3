"""Left/right placement and item order per participant, reproducible from recorded seeds.

The paper (§8.1) assigned the two videos of every item randomly to the left or the right.
The analysis needs to know which method was on which side to sign the scores, so the
placement must be recorded; we also want it reproducible, so that an audit can recompute
every participant's screen from two numbers.

- ``participant_seed(study_seed, token)`` derives one 63-bit seed per participant from the
  study's seed (stored in the study definition) and the participant's opaque token. It is
  stored with every answer (``placement_seed`` in the export).
- ``placement(seed, item_id, ...)`` decides the sides of one item from that seed and the
  item id, independently per item (a fair coin per item, not a balanced design: the paper
  says "randomly assigned").
- ``item_order(seed, item_ids)`` gives the participant's item order when the definition asks
  for shuffled items.
- ``item_url_id(study_seed, item_id)`` is the opaque id of an item in participants' URLs:
  item ids name the baseline (``lookat-01``), which a participant must not see; the export
  keeps the real item id.

All three hash with SHA-256 rather than a PRNG so that the result does not depend on the
Python or NumPy version (``random.shuffle``'s algorithm is not guaranteed stable).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

from studykit.errors import SurveyError

__all__ = ["SEED_BITS", "participant_seed", "placement", "item_order", "item_url_id"]

#: Seeds fit in a signed 64-bit SQLite INTEGER and a pandas Int64 column.
SEED_BITS = 63


def _hash_int(*parts: object) -> int:
    text = "\x1f".join(str(p) for p in parts).encode("utf-8")
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "big") >> (64 - SEED_BITS)


def _check_seed(seed: int, name: str) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**SEED_BITS:
        raise SurveyError(f"{name} must be an integer in [0, 2**{SEED_BITS}), got {seed!r}")
    return seed


def participant_seed(study_seed: int, token: str) -> int:
    """The placement seed (int in [0, 2**63)) of participant ``token`` in a study."""
    _check_seed(study_seed, "study_seed")
    if not isinstance(token, str) or not token:
        raise SurveyError(f"participant token must be a non-empty string, got {token!r}")
    return _hash_int("participant", study_seed, token)


def placement(seed: int, item_id: str, reference: str, baseline: str) -> tuple[str, str]:
    """``(left_method, right_method)`` of item ``item_id`` for a participant with ``seed``."""
    _check_seed(seed, "placement seed")
    if reference == baseline:
        raise SurveyError(f"item {item_id!r}: reference and baseline are both {reference!r}")
    reference_left = _hash_int("placement", seed, item_id) & 1 == 1
    return (reference, baseline) if reference_left else (baseline, reference)


def item_order(seed: int, item_ids: Sequence[str], shuffle: bool = True) -> list[str]:
    """The order in which a participant with ``seed`` sees ``item_ids``.

    With ``shuffle=False`` the definition's order is kept.
    """
    _check_seed(seed, "placement seed")
    ids = list(item_ids)
    if len(set(ids)) != len(ids):
        raise SurveyError(f"item ids must be unique, got {ids}")
    if not shuffle:
        return ids
    return sorted(ids, key=lambda item: (_hash_int("order", seed, item), item))


def item_url_id(study_seed: int, item_id: str) -> str:
    """The opaque id (16 lower-case hex digits) of item ``item_id`` in participants' URLs.

    Derived from the study seed (which participants never see), so it is stable across
    restarts and reproducible from the definition, but says nothing about the comparison.
    """
    _check_seed(study_seed, "study_seed")
    if not isinstance(item_id, str) or not item_id:
        raise SurveyError(f"item id must be a non-empty string, got {item_id!r}")
    text = "\x1f".join(("item-url", str(study_seed), item_id)).encode("utf-8")
    return hashlib.sha256(text).hexdigest()[:16]

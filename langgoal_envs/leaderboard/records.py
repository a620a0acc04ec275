"""Verification records and their signatures: what ``langgoal leaderboard verify`` found, in a form a pull request cannot forge.

A record, ``verified/<entry>.json``::

    {"format": "langgoal-verification-1", "submission": "<entry>.json", "sha256": "<the stored file's SHA-256>",
     "training_seeds": [0, 1], "agent": "actrce-dqn",
     "claims": {"training_frames": "checked", "encoder": "checked", "advice_budget": "claimed", "learning_curves": "claimed"},
     "date": "YYYY-MM-DD", "package_versions": {...},
     "signature": {"algorithm": "hmac-sha256", "key_id": "<16 hex>", "value": "<64 hex>"}}

``agent`` says which spec the verification ran; nothing ever runs it (the board runs only a
submission's declared agent specs, :func:`.board.reverify_plan`). ``claims`` says which of the
submission's claims that outcomes cannot show were checked against the agent's own training
facts (the checkpoint's metadata, for agents whose factory tells them) and which stand as claimed.

**Signatures.** Anyone with a pull request can add a record, so a record counts only when the
board can check it: an HMAC-SHA256 over the record's other fields under a key held outside the
repository by whoever runs verification: the text of ``LANGGOAL_BOARD_KEY``, or the file named by
``LANGGOAL_BOARD_KEY_FILE`` (in a maintainer's CI, a repository secret exposed to the verify and
build jobs only). ``verify`` signs with that key when one is set and writes an unsigned record
otherwise; ``build`` checks every record with the same key. HMAC is symmetric: only a holder of
the key can check a signature, so a page built without it counts only the entries it verified
itself (:func:`status`, ``"here"`` on the page).

Records written before signatures (no ``format``) still read, as unsigned records whose claims
were not checked.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from langgoal_envs.evaluation import files

FORMAT = "langgoal-verification-1"
KEY_ENV = "LANGGOAL_BOARD_KEY"
KEY_FILE_ENV = "LANGGOAL_BOARD_KEY_FILE"
#: Shortest key accepted (characters): 32 hex digits are 128 bits.
MIN_KEY_CHARS = 32
MAX_KEY_BYTES = 4096
MAX_RECORD_BYTES = 64 * 1024
ALGORITHM = "hmac-sha256"
#: Claims of a submission that its outcomes cannot show, each "checked" (against the agent's training facts) or "claimed".
CLAIMS = ("training_frames", "encoder", "advice_budget", "learning_curves")
CLAIM_STATES = ("checked", "claimed")
FIELDS = ("format", "submission", "sha256", "training_seeds", "agent", "claims", "date", "package_versions", "signature")
#: What makes a record not count, as the page says it (``status`` -> reason).
REASONS = {
    "unsigned": "its record is not signed",
    "no key": "no key was given to this build to check its record's signature",
    "other key": "its record is signed with another key",
    "bad signature": "its record's signature does not match the record (edited or forged)",
    "stale": "its record is of another version of the file",
}
_HEX64 = re.compile(r"^[0-9a-f]{64}$")
_HEX16 = re.compile(r"^[0-9a-f]{16}$")
_NEW_KEY = "python -c 'import secrets; print(secrets.token_hex(32))'"


class RecordError(ValueError):
    """A verification record that cannot be read or trusted as a record; the message names the file and what to do."""


class SigningKeyError(ValueError):
    """A signing key that is set but unusable (too short, unreadable, inside the board)."""


@dataclass(frozen=True)
class Key:
    """A signing key: the secret and a public id (an HMAC of a fixed text, so the id reveals nothing of the secret)."""

    secret: bytes = field(repr=False)
    id: str = ""

    @classmethod
    def from_text(cls, text: str, source: str) -> "Key":
        """A key from its text (ends stripped); ``source`` names where it came from in errors."""
        text = text.strip()
        if len(text) < MIN_KEY_CHARS:
            raise SigningKeyError(f"the key in {source} has {len(text)} characters; use at least {MIN_KEY_CHARS} "
                            f"(make one with {_NEW_KEY})")
        secret = text.encode("utf-8")
        return cls(secret, hmac.new(secret, b"langgoal board key id", hashlib.sha256).hexdigest()[:16])


def load_key(board: str | Path | None = None, environ: Mapping[str, str] | None = None) -> Key | None:
    """The signing key from ``LANGGOAL_BOARD_KEY`` or ``LANGGOAL_BOARD_KEY_FILE``, or None when neither is set.

    A key file inside the board folder ``board`` is refused: it would be committed with the records it signs.
    """
    env = os.environ if environ is None else environ
    text, path = env.get(KEY_ENV), env.get(KEY_FILE_ENV)
    if text and path:
        raise SigningKeyError(f"both {KEY_ENV} and {KEY_FILE_ENV} are set; set one of them")
    if text:
        return Key.from_text(text, KEY_ENV)
    if not path:
        return None
    key_file = Path(path).expanduser()
    if board is not None:
        inside = Path(board).resolve()
        if key_file.resolve() == inside or inside in key_file.resolve().parents:
            raise SigningKeyError(f"{KEY_FILE_ENV}={path} lies inside the board folder {board}, where it would be committed "
                            "with the records it signs; keep the key outside the repository")
    try:
        raw = files.read_regular(key_file, MAX_KEY_BYTES)
    except (OSError, files.NotAFileError) as err:
        raise SigningKeyError(f"{KEY_FILE_ENV}={path}: cannot read the key: {err}") from None
    try:
        return Key.from_text(raw.decode("utf-8"), f"{KEY_FILE_ENV}={path}")
    except UnicodeDecodeError:
        raise SigningKeyError(f"{KEY_FILE_ENV}={path} is not UTF-8 text; write the key as text ({_NEW_KEY})") from None


# ---------------------------------------------------------------- signing
def _message(record: Mapping[str, Any]) -> bytes:
    """What the signature covers: every field but the signature, in one canonical JSON form."""
    body = {k: v for k, v in record.items() if k != "signature"}
    return b"langgoal verification record\n" + json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


def sign(record: Mapping[str, Any], key: Key | None) -> dict[str, Any]:
    """``record`` with its signature under ``key`` (``None``: unsigned, ``"signature": null``)."""
    out = {k: v for k, v in record.items() if k != "signature"}
    out["signature"] = None if key is None else {
        "algorithm": ALGORITHM, "key_id": key.id, "value": hmac.new(key.secret, _message(out), hashlib.sha256).hexdigest()}
    return out


def status(record: Mapping[str, Any], key: Key | None, sha256: str | None = None) -> str:
    """``"signed"`` when ``record`` holds a valid signature under ``key`` (and is of the file with ``sha256``), else why not.

    The other answers are the keys of :data:`REASONS`.
    """
    if sha256 is not None and record.get("sha256") != sha256:
        return "stale"
    sig = record.get("signature")
    if not sig:
        return "unsigned"
    if key is None:
        return "no key"
    if sig["key_id"] != key.id:
        return "other key"
    expected = hmac.new(key.secret, _message(record), hashlib.sha256).hexdigest()
    return "signed" if hmac.compare_digest(expected, sig["value"]) else "bad signature"


# ---------------------------------------------------------------- files
def make(submission_name: str, sha256: str, training_seeds: Any, agent: str, claims: Mapping[str, str],
         date: str, package_versions: Mapping[str, str], key: Key | None) -> dict[str, Any]:
    """A new record, signed under ``key`` (or unsigned)."""
    record = {"format": FORMAT, "submission": submission_name, "sha256": sha256,
              "training_seeds": sorted(int(s) for s in training_seeds), "agent": agent,
              "claims": {c: claims.get(c, "claimed") for c in CLAIMS}, "date": date,
              "package_versions": dict(package_versions)}
    return sign(record, key)


def write(path: str | Path, record: Mapping[str, Any]) -> Path:
    """Write a record whole or not at all (:func:`langgoal_envs.evaluation.files.atomic_write`)."""
    return files.atomic_write(path, (json.dumps(record, indent=2) + "\n").encode("utf-8"), replace=True)


def read(path: str | Path) -> dict[str, Any]:
    """A record, checked field by field; a record from before signatures reads as unsigned with nothing checked.

    Anything else (not JSON, a list, a wrong field) raises :class:`RecordError` naming the file and what to do.
    """
    from langgoal_envs.evaluation import submission

    p = Path(path)
    try:
        data = submission.loads(files.read_regular(p, MAX_RECORD_BYTES))
        return _checked(data)
    except (submission.SubmissionError, files.NotAFileError, ValueError) as err:
        raise RecordError(f"{p} is not a verification record ({err}); delete it, then run `langgoal leaderboard "
                          "verify` on its entry again to write a new one") from None


def _checked(data: dict[str, Any]) -> dict[str, Any]:
    """The record ``data`` with every field checked (raises ValueError naming the field); legacy records upgraded."""
    if "format" not in data:  # before signatures: no format, no claims, no signature
        data = {"format": FORMAT, **data, "claims": {c: "claimed" for c in CLAIMS}, "signature": None}
    unknown = sorted(set(data) - set(FIELDS))
    missing = [k for k in FIELDS if k not in data]
    if unknown or missing:
        raise ValueError(f"unknown fields {unknown}" if unknown else f"missing fields {missing}")
    if data["format"] != FORMAT:
        raise ValueError(f"format is {data['format']!r}; expected {FORMAT!r}")
    if not isinstance(data["submission"], str) or not isinstance(data["agent"], str) or len(data["agent"]) > 300:
        raise ValueError("submission and agent must be strings (agent at most 300 characters)")
    if not isinstance(data["sha256"], str) or not _HEX64.match(data["sha256"]):
        raise ValueError("sha256 must be 64 lowercase hex digits")
    seeds = data["training_seeds"]
    if (not isinstance(seeds, list) or not seeds or len(seeds) > 100 or len(set(seeds)) != len(seeds)
            or any(isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**32 for s in seeds)):
        raise ValueError("training_seeds must be a list of 1-100 distinct ints in 0..2**32-1")
    claims = data["claims"]
    if not isinstance(claims, dict) or set(claims) != set(CLAIMS) or any(v not in CLAIM_STATES for v in claims.values()):
        raise ValueError(f"claims must map each of {list(CLAIMS)} to one of {list(CLAIM_STATES)}")
    if not isinstance(data["date"], str) or len(data["date"]) != 10:
        raise ValueError("date must be YYYY-MM-DD")
    pv = data["package_versions"]
    if not isinstance(pv, dict) or len(pv) > 50 or any(not isinstance(k, str) or not isinstance(v, str) for k, v in pv.items()):
        raise ValueError("package_versions must map at most 50 names to version strings")
    sig = data["signature"]
    if sig is not None and (not isinstance(sig, dict) or set(sig) != {"algorithm", "key_id", "value"}
                            or sig["algorithm"] != ALGORITHM or not isinstance(sig["key_id"], str)
                            or not _HEX16.match(sig["key_id"]) or not isinstance(sig["value"], str)
                            or not _HEX64.match(sig["value"])):
        raise ValueError(f"signature must be null or {{algorithm: {ALGORITHM!r}, key_id: 16 hex, value: 64 hex}}")
    return data

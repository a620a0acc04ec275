"""How the leaderboard page writes numbers, names and links.

* :func:`frames`: training frames rounded for reading (``900,001`` -> ``"900k"``,
  ``2,000,003`` -> ``"2.0M"``); the page keeps the exact count in a tooltip.
* :func:`frames_span`: frames of several training seeds, one number where they round alike,
  else their range (``"500k-650k"``, with an en dash).
* :func:`advice`: the advice budget (a fraction of training frames) as a percentage
  (``1.0`` -> ``"100%"``, ``0.01`` -> ``"1%"``, ``None`` -> ``"none"``).
* :func:`short_name`: an agent name without the items of its trailing parenthesis that
  only repeat where it is shown (``"ACTRCE-DQN (gru, KGW-Single-v0)"`` in KGW-Single-v0's
  section reads ``"ACTRCE-DQN (gru)"``): :func:`section_name` in an env's section,
  :func:`suite_name` in a suite view, and :func:`shown_names` every name an entry is shown
  under, place by place.
* :func:`clash`: where on the page two entries' names would pass for one another
  (:func:`langgoal_envs.evaluation.names.confusable`), compared as :func:`shown_names` gives
  them (in an env's section without that env, in a suite view without the suite's envs), so
  ``DQN (gru)`` cannot join ``DQN (gru, KGW-Single-v0)`` in KGW-Single-v0's section.
* :func:`safe_url` (http/https links only) and :func:`commit_url` (a commit hash links
  only when the entry's URL is a repository on a known forge).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from urllib.parse import urlparse

from langgoal_envs import family
from langgoal_envs.evaluation import names
from langgoal_envs.evaluation.protocol import suite

#: Forges whose repository URLs are ``https://HOST/OWNER/REPO``, and the path of a commit under a repository.
FORGES: dict[str, str] = {
    "github.com": "commit",
    "gitlab.com": "-/commit",
    "codeberg.org": "commit",
    "bitbucket.org": "commits",
}
#: Places of :func:`shown_names`: the submissions list, and the prefix of a suite view's (an env's section is its id).
LIST_PLACE = "submissions"
SUITE_PLACE = "suite:"
_PATH_PART = re.compile(r"^[A-Za-z0-9_.-]+$")
_COMMIT = re.compile(r"^[0-9a-f]{7,40}$")


def frames(n: int) -> str:
    """``n`` frames rounded for reading: exact below 1,000, then ``k`` (whole), ``M`` and ``B`` (one decimal below 10).

    Raises:
        ValueError: ``n`` is not an int >= 0 (a bool is refused too).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"frames={n!r}; it must be an int >= 0")
    if n < 1000:
        return str(n)
    for unit, scale in (("k", 10**3), ("M", 10**6), ("B", 10**9)):
        value = n / scale
        text = f"{value:.0f}" if unit == "k" else f"{value:.1f}"
        if unit != "k" and float(text) >= 10:
            text = f"{value:.0f}"  # 9.96M reads 10M, not 10.0M
        if float(text) < 1000 or unit == "B":  # 999,600 rounds to 1000k: write it as 1.0M
            return f"{text}{unit}"
    raise AssertionError("unreachable")


def frames_span(counts: Iterable[int]) -> str:
    """Frames of several training seeds: ``"900k"`` where all round alike, else ``"fewest-most"`` with an en dash (rounded).

    Raises:
        ValueError: no counts, or a count :func:`frames` refuses.
    """
    shown = sorted(set(counts))
    if not shown:
        raise ValueError("frames_span needs at least one count")
    low, high = frames(shown[0]), frames(shown[-1])
    return low if low == high else f"{low}\u2013{high}"


def advice(budget: float | None) -> str:
    """The advice budget as a share of training frames (``"100%"``), or ``"none"`` for an agent given no advice.

    Raises:
        ValueError: ``budget`` is not None or a finite number in 0..1.
    """
    if budget is None:
        return "none"
    if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not math.isfinite(budget) or not 0 <= budget <= 1:
        raise ValueError(f"advice budget {budget!r}; it must be None or a fraction of frames in 0..1")
    return f"{budget * 100:.3g}%"


def short_name(name: str, redundant: Iterable[str]) -> str:
    """``name`` without the items of its trailing ``(a, b, ...)`` that equal one of ``redundant`` (case-blind).

    Only whole comma-separated items of a parenthesis that ends the name are dropped (an
    empty parenthesis goes with them), so ``"X (gru, KGW-Single-v0)"`` loses the env but
    ``"X (gru, KGW-Single-6Lava-v0)"`` keeps it where ``redundant`` is KGW-Single-v0's.
    A name that would be left empty is returned whole.
    """
    drop = {r.casefold() for r in redundant}
    match = re.fullmatch(r"(.*?)\s*\(([^()]*)\)", name)
    if not match or not drop:
        return name
    head, inner = match.groups()
    items = [item.strip() for item in inner.split(",")]
    kept = [item for item in items if item.casefold() not in drop]
    if len(kept) == len(items) or not head:
        return name
    return f"{head} ({', '.join(kept)})" if kept else head


def section_words(env_id: str) -> list[str]:
    """What a name need not say inside ``env_id``'s section: the env's id, its short id, its family's name."""
    return [env_id, env_id.split("/")[-1], family(env_id)]


def suite_words(fam: str) -> list[str]:
    """What a name need not say inside the suite view of family ``fam``: every registered env of it (ids and short
    ids, whether or not on the board, so a name reads the same as the board grows) and the family's name."""
    envs = suite(fam)
    return [*envs, *(e.split("/")[-1] for e in envs), fam]


def section_name(name: str, env_id: str) -> str:
    """``name`` as ``env_id``'s section shows it (:func:`short_name` with :func:`section_words`)."""
    return short_name(name, section_words(env_id))


def suite_name(name: str, fam: str) -> str:
    """``name`` as family ``fam``'s suite view shows an agent gathered under it (:func:`short_name`, :func:`suite_words`)."""
    return short_name(name, suite_words(fam))


def shown_names(name: str, env_ids: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """Every place of the page that names an entry of ``name`` with results on ``env_ids``, and how it reads there.

    :data:`LIST_PLACE` (the submissions list): the full name; each env id (its section): :func:`section_name`;
    ``SUITE_PLACE + family`` for each family the entry has an env of: :func:`suite_name` (the agent it is
    gathered into) first, then the full name (under which it stands apart when not gathered, :mod:`.suite_agents`).
    """
    places: dict[str, tuple[str, ...]] = {LIST_PLACE: (name,)}
    for env_id in env_ids:
        places[env_id] = (section_name(name, env_id),)
        places[SUITE_PLACE + family(env_id)] = (suite_name(name, family(env_id)), name)
    return places


def place_title(place: str) -> str:
    """A :func:`shown_names` place in words (``"LangGoal/KGW-Single-v0's section"``, ``"the kgw suite view"``)."""
    if place == LIST_PLACE:
        return "the submissions list"
    if place.startswith(SUITE_PLACE):
        return f"the {place.removeprefix(SUITE_PLACE)} suite view"
    return f"{place}'s section"


def clash(a: str, a_envs: Iterable[str], b: str, b_envs: Iterable[str]) -> str | None:
    """Where on the page the names of two entries (with results on ``a_envs`` / ``b_envs``) would pass for one another.

    Returns ``None``, or the place and how the two names read there. Each place compares the names as
    :func:`shown_names` gives them. Two entries of one suite whose shortened names are equal and
    whose envs are apart are one agent of the suite view by design (:mod:`.suite_agents`), so that pair of
    names does not clash there; each entry's full name, under which it may stand apart, still must not.
    """
    a_envs, b_envs = tuple(a_envs), tuple(b_envs)
    shown_a, shown_b = shown_names(a, a_envs), shown_names(b, b_envs)
    for place in sorted(shown_a.keys() & shown_b.keys()):
        fam = place.removeprefix(SUITE_PLACE) if place.startswith(SUITE_PLACE) else None
        gathered = fam is not None and not {e for e in a_envs if family(e) == fam} & set(b_envs)
        for i, x in enumerate(shown_a[place]):
            for j, y in enumerate(shown_b[place]):
                if gathered and i == j == 0 and x == y:
                    continue  # one agent of the suite view
                if names.confusable(x, y):
                    return f"in {place_title(place)} they read {x!r} and {y!r}"
    return None


def safe_url(url: str | None) -> str | None:
    """``url`` if it is an http(s) URL with a host, else None (no ``javascript:``, ``data:``, relative links)."""
    if not url:
        return None
    parsed = urlparse(url)
    return url if parsed.scheme in ("http", "https") and parsed.netloc else None


def commit_url(url: str | None, commit: str) -> str | None:
    """The web page of ``commit`` when ``url`` is a repository on one of :data:`FORGES`, else None.

    The repository is the URL's first two path segments (``/OWNER/REPO``, a ``.git`` suffix
    dropped), so a link into the repository (``.../tree/main/x``) names it too. A commit of
    ``"unknown"`` or anything but 7-40 lowercase hex digits links nowhere.
    """
    url = safe_url(url)
    if url is None or not _COMMIT.match(commit or ""):
        return None
    parsed = urlparse(url)
    host = (parsed.hostname or "").lower()
    host = host[4:] if host.startswith("www.") else host
    if host not in FORGES:
        return None
    parts = [p for p in parsed.path.split("/") if p]
    if len(parts) < 2:
        return None
    owner, repo = parts[0], parts[1].removesuffix(".git")
    if not (_PATH_PART.match(owner) and _PATH_PART.match(repo)):
        return None
    return f"https://{host}/{owner}/{repo}/{FORGES[host]}/{commit}"

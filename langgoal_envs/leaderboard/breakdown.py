"""Success per instruction: the numbers of the page's per-instruction heat maps.

Every episode of a submission carries its ``instruction``. For one entry, env and split,
:func:`per_instruction` pools the episodes of every training seed (each seed plays the
same balanced episode list, so this is the mean of the per-seed rates) and returns
``{instruction: (successes, episodes)}``.

The synonym splits phrase the same goals differently (``train-syn`` holds 134 phrasings
of KGW-Compose's 17 ``train`` goals, a few episodes each), so their episodes are grouped
by **canonical** instruction (:func:`canonical_forms`, the env language's own
``canonical``): the ``train-syn`` cell of "Reach red goal" is the success over every
synonym phrasing of it. That puts MT and MT + synonyms (and ZSL and ZSL + synonyms) on the
same columns, which is what shows whether synonyms, rather than the goal, fail.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

#: The split each split's instructions are grouped under (synonym splits by their canonical goals).
BASE_SPLIT = {"train": "train", "test": "test", "train-syn": "train", "test-syn": "test"}


@cache
def canonical_forms(env_id: str) -> Callable[[str], str]:
    """The canonical-instruction function of ``env_id``'s language.

    The language is the family's shared one for the env's registered variant (what the env's
    own ``language`` is), got without making the env: a Doom env would start its engine.
    """
    import langgoal_envs  # noqa: F401  (registers the envs)
    from langgoal_envs.env_registry import language_of

    return language_of(env_id).canonical


def per_instruction(split_block: Mapping[str, Any], canonical: Callable[[str], str] | None = None) -> dict[str, tuple[int, int]]:
    """``{instruction: (successes, episodes)}`` over every run of one split, keyed by ``canonical(instruction)`` if given.

    Instructions appear in the order their first episode does.
    """
    counts: dict[str, list[int]] = {}
    for run in split_block["runs"]:
        for episode in run["episodes"]:
            key = canonical(episode["instruction"]) if canonical else episode["instruction"]
            cell = counts.setdefault(key, [0, 0])
            cell[0] += bool(episode["success"])
            cell[1] += 1
    return {k: (s, n) for k, (s, n) in counts.items()}

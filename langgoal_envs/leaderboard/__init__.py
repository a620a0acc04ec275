"""The leaderboard: its store (submit, verify, reproduce), its verification records and its static page.

It sits on the protocol layer (:mod:`langgoal_envs.evaluation`: episodes, runner, submission
format, names), which imports nothing of it; ``tests/test_layers.py`` checks both directions.
The board's files live in the repository's ``leaderboard/`` folder; this package is the code
that writes them (``langgoal leaderboard``, :mod:`.cli`).

Modules: :mod:`.board` (submit, verify, reproduce), :mod:`.fresh` (verify's fresh-episode
check), :mod:`.records` (verification records and their signatures), :mod:`.lock` (one process
at a time on a board), :mod:`.review` (a pull request's check), :mod:`.site` (the static page)
with :mod:`.display` (how numbers and names read, and where two names would clash),
:mod:`.curves` (frames to reach a success level), :mod:`.breakdown` (success per instruction),
:mod:`.suite_agents` (agents trained per env, gathered over a suite), :mod:`.paper` (the ACTRCE
paper's numbers), :mod:`.plots` (its pictures) and :mod:`.picture_cache` (each drawn once),
:mod:`.cli` (``langgoal leaderboard``).

Its modules are imported by name (``from langgoal_envs.leaderboard import board, site``); this
file imports none of them, so ``langgoal leaderboard --help`` loads no matplotlib.
"""

"""The evaluation protocol and the Python API behind ``langgoal evaluate`` and the leaderboard.

Typical use::

    from langgoal_envs.evaluation import evaluate, evaluate_submission

    outcomes = evaluate("oracle", env="kgw", splits="all", workers=2)
    evaluate_submission("my_pkg.agents:make", "my-agent.json", training_seeds=[0, 1, 2],
                        metadata={"agent": "My agent", "authors": ["Me"], "training_frames": 10**6,
                                  "advice_budget": 1.0, "encoder": "gru"})

Modules: :mod:`.protocol` (episode lists, agent seeds), :mod:`.metrics`, :mod:`.runner`,
:mod:`.agent_process` (the unprivileged agent's worker process),
:mod:`.submission` (format and validator), :mod:`.names` (what shown text may hold,
confusable names, slugs), :mod:`.board` (submit, verify, reproduce), :mod:`.records`
(verification records and their signatures), :mod:`.files` (regular files only, atomic
writes), :mod:`.lock` (one process at a time on a board), :mod:`.site` (the static page) with :mod:`.display` (how
numbers and names read), :mod:`.curves` (frames to reach a success level), :mod:`.breakdown`
(success per instruction), :mod:`.suite_agents` (agents trained per env, gathered over a
suite) and :mod:`.plots` (its pictures), :mod:`.ray_backend` (protocol episodes as Ray tasks),
:mod:`.cli` (``langgoal evaluate``).
"""

from langgoal_envs.evaluation.protocol import PROTOCOL, PROTOCOL_VERSION, Protocol, ProtocolEpisode, suite
from langgoal_envs.evaluation.runner import ProtocolRun, evaluate, evaluate_submission, run_protocol
from langgoal_envs.evaluation.submission import SubmissionError, validate

__all__ = [
    "PROTOCOL",
    "PROTOCOL_VERSION",
    "Protocol",
    "ProtocolEpisode",
    "ProtocolRun",
    "SubmissionError",
    "evaluate",
    "evaluate_submission",
    "run_protocol",
    "suite",
    "validate",
]

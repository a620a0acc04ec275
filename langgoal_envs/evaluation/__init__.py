"""The evaluation protocol and the Python API behind ``langgoal evaluate`` and the submission files.

Typical use::

    from langgoal_envs.evaluation import evaluate, evaluate_submission

    outcomes = evaluate("oracle", env="kgw", splits="all", workers=2)
    evaluate_submission("my_pkg.agents:make", "my-agent.json", training_seeds=[0, 1, 2],
                        metadata={"agent": "My agent", "authors": ["Me"], "training_frames": 10**6,
                                  "advice_budget": 1.0, "encoder": "gru"})

Modules: :mod:`.protocol` (episode lists, agent seeds), :mod:`.metrics`, :mod:`.runner`,
:mod:`.agent_process` (the unprivileged agent's worker process), :mod:`.sandbox` (bubblewrap
around it), :mod:`.submission` (format and validator), :mod:`.names` (what shown text may hold,
confusable names, slugs), :mod:`.files` (regular files only, atomic writes),
:mod:`.ray_backend` (protocol episodes as Ray tasks), :mod:`.cli` (``langgoal evaluate``).

This is the protocol layer: it imports nothing of :mod:`langgoal_envs.leaderboard` (the board
and its page), which builds on it (``tests/test_layers.py`` holds both directions).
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

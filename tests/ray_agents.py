"""Agents that tests/test_ray.py hands to Ray workers by name (``ray_agents:...``).

The tests put this folder on the PYTHONPATH of the Ray they start, so a worker imports
this module as ``langgoal evaluate`` would import a user's agent module.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

from langgoal_envs.agents import RandomAgent


class DiesOnce(RandomAgent):
    """The random agent, but the first process anywhere to reach its third action kills itself (SIGKILL).

    ``marker`` is created (exclusively, holding the pid) just before the kill, so exactly one
    process dies, mid-episode; the episode rows are the random agent's. It plays one episode at a
    time (``act``, not the random agent's ``act_batch``).
    """

    lockstep = False

    def __init__(self, action_space: Any, marker: str) -> None:
        super().__init__(action_space)
        self.marker, self.steps = marker, 0

    def act(self, observation: Any) -> Any:
        self.steps += 1
        if self.steps == 3:
            try:
                fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                pass
            else:
                os.write(fd, str(os.getpid()).encode())
                os.close(fd)
                os.kill(os.getpid(), signal.SIGKILL)
        return super().act(observation)


def dies_once(action_space: Any, marker: str, nodes: str) -> DiesOnce:
    """A :class:`DiesOnce`; records the Ray node it was built on as a file under ``nodes``.

    It is built in the agent's worker process, started by a Ray task: the node is told by the
    raylet's pid that the task's process hands on in its environment.
    """
    (Path(nodes) / os.environ["RAY_RAYLET_PID"]).touch()
    return DiesOnce(action_space, marker)


def broken(log: str, **_: Any) -> Any:
    """An agent whose checkpoint is missing: notes the attempt in ``log``, then raises."""
    with open(log, "a", encoding="utf-8") as f:
        f.write("load\n")
    raise ValueError(f"no checkpoint at {log}.pt (the agent cannot load)")

"""The sandbox ``verify`` and ``reproduce`` run an agent that is not ours in (langgoal_envs/evaluation/sandbox.py).

Real bubblewrap (``apt-get install bubblewrap``; ``.ci/run`` installs it), real limits, real agents from
``tests/cheating_agents.py``.
"""

from __future__ import annotations

import json
import os
import socket

import pytest

from langgoal_envs.agents import is_ours
from langgoal_envs.evaluation import Protocol, evaluate, run_protocol, submission
from langgoal_envs.leaderboard import board
from langgoal_envs.evaluation import sandbox as sandbox_module
from langgoal_envs.evaluation.agent_process import AgentProcessDied, AgentTimeout
from langgoal_envs.evaluation.sandbox import Sandbox, SandboxRefused, SandboxUnavailable, sandbox_for
from langgoal_envs.leaderboard.cli import main as board_main

ENV = "LangGoal/KGW-Single-v0"
SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
ONE = Protocol(episodes_per_split={"kgw": 1, "doom": 1})
META = {"agent": "outsider", "authors": ["Someone"], "training_frames": 0, "advice_budget": None, "encoder": "none"}


def _stored_entry(tmp_path, privileged=False, protocol=SMALL):
    """A stored entry (random's outcomes), to verify outside agents against."""
    root = tmp_path / "lb"
    f = tmp_path / "entry.json"
    runs = {0: evaluate("random", ENV, protocol=protocol, progress=False)}
    submission.write(f, submission.build(dict(META, privileged=privileged), runs, protocol=protocol), protocol=protocol)
    return board.submit(f, root, protocol), root


def _probe(tmp_path, monkeypatch, **verify_kwargs):
    """What ``cheating_agents:probe`` finds when verify runs it, and the facts the test planted."""
    stored, root = _stored_entry(tmp_path)
    secret_file = tmp_path / "elsewhere" / "key"
    secret_file.parent.mkdir()
    secret_file.write_text("hunter2")
    checkpoint = tmp_path / "checkpoint.txt"
    checkpoint.write_text("weights")
    monkeypatch.setenv("LANGGOAL_TEST_TOKEN", "token-of-the-evaluator")
    server = socket.create_server(("127.0.0.1", 0))
    try:
        kwargs = {"port": server.getsockname()[1], "look": [str(secret_file), os.path.expanduser("~")],
                  "variable": "LANGGOAL_TEST_TOKEN", "given": str(checkpoint)}
        with pytest.raises(RuntimeError, match="^probe:") as err:
            board.verify(stored, "cheating_agents:probe", root, agent_kwargs=kwargs, protocol=SMALL, progress=False,
                         **verify_kwargs)
    finally:
        server.close()
    return json.loads(str(err.value).removeprefix("probe:")), str(secret_file)


def test_a_sandboxed_agent_reaches_no_network_no_files_no_variables_and_no_process(tmp_path, monkeypatch):
    found, secret_file = _probe(tmp_path, monkeypatch)
    assert found["network"] is not True and "Error" in found["network"]  # not even the evaluator's loopback
    # only what it needs is there: not the planted file, nothing of the home folder but the interpreter's path
    home = os.path.expanduser("~")
    assert found["read"][secret_file] is False
    assert set(found["listed"][home] or []) <= {p.split("/")[len(home.split("/"))] for p in sandbox_module.read_only_paths()
                                                if p.startswith(home + "/")}
    assert len(found["listed"][home] or []) < len(os.listdir(home))
    assert found["given"] == "weights"  # a path its arguments name is (read-only)
    assert found["variable"] is None
    assert found["write"] == "OSError"  # read-only outside its /tmp
    assert len(found["processes"]) <= 3 and os.getpid() not in found["processes"]  # its own process namespace
    assert found["capabilities"] == "0000000000000000"
    assert (found["cpu"], found["memory"]) == (Sandbox().cpu_seconds, Sandbox().memory_bytes)
    # the same agent unsandboxed (--no-sandbox) reaches all of it: the sandbox is what made the difference
    (tmp_path / "open").mkdir()
    found, secret_file = _probe(tmp_path / "open", monkeypatch, sandbox=False)
    assert found["network"] is True and found["read"][secret_file] is True
    assert found["variable"] == "token-of-the-evaluator" and found["write"] is True


def test_the_sandbox_s_limits_hold(tmp_path):
    with pytest.raises(AgentProcessDied, match="(SIGXCPU|SIGKILL).*sandboxed: killed past 2 CPU seconds"):
        run_protocol("cheating_agents:Spinner", ENV, "train", protocol=ONE, progress=False,
                     sandbox=Sandbox(cpu_seconds=2))
    with pytest.raises(MemoryError):
        run_protocol("cheating_agents:hog", ENV, "train", agent_kwargs={"gib": 3}, protocol=ONE, progress=False,
                     sandbox=Sandbox(memory_bytes=2 << 30))
    with pytest.raises(AgentTimeout, match="no answer in 2 s"):
        run_protocol("cheating_agents:Sleeper", ENV, "train", agent_kwargs={"seconds": 60}, protocol=ONE, progress=False,
                     sandbox=Sandbox(reply_timeout=2))
    # within its limits a sandboxed agent plays as it plays anywhere
    assert run_protocol("random", ENV, "all", protocol=SMALL, progress=False, sandbox=Sandbox()).outcomes == \
        evaluate("random", ENV, "all", protocol=SMALL, progress=False)


def test_only_outside_agents_are_sandboxed_and_a_privileged_one_is_refused(tmp_path):
    assert all(is_ours(s) for s in ("random", "oracle", "actrce-dqn", "langgoal_baselines.agent:dqn"))
    assert not any(is_ours(s) for s in ("cheating_agents:Peeker", "sys:exit", "langgoal_envs_x:y", "langgoal_envs.no:y"))
    assert sandbox_for("actrce-dqn", None, privileged=False) is None
    assert sandbox_for("oracle", None, privileged=True) is None
    assert isinstance(sandbox_for("cheating_agents:Peeker", None, privileged=False), Sandbox)
    assert sandbox_for("cheating_agents:Peeker", None, privileged=False, sandboxed=False) is None
    stored, root = _stored_entry(tmp_path, privileged=True)
    with pytest.raises(SandboxRefused, match="privileged: a privileged agent runs in the evaluator's process"):
        board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False)
    with pytest.raises(ValueError, match="cannot be sandboxed"):
        run_protocol("random", ENV, "train", protocol=ONE, progress=False, privileged=True, sandbox=Sandbox())


def test_without_bwrap_verify_refuses_an_outside_agent_unless_told_otherwise(tmp_path, monkeypatch, capsys):
    stored, root = _stored_entry(tmp_path, protocol=Protocol())  # the command line verifies on the official protocol
    monkeypatch.setenv("PATH", str(tmp_path / "no-bwrap-here"))
    sandbox_module._bwrap_works.cache_clear()
    try:
        with pytest.raises(SandboxUnavailable, match="bwrap is not installed.*apt-get install bubblewrap.*--no-sandbox"):
            board.verify(stored, "cheating_agents:GcSnooper", root, progress=False)
        args = ["verify", str(stored), "--agent", "cheating_agents:GcSnooper", "--root", str(root), "--no-progress"]
        assert board_main(args) == 1
        assert "apt-get install bubblewrap" in capsys.readouterr().err
        # told, it runs unsandboxed; reaching no env, the snooper plays as random does: the entry's outcomes
        assert board_main([*args, "--no-sandbox"]) == 0
        assert "verified: every episode matches" in capsys.readouterr().out
        assert board.verify(stored, "random", root, progress=False)[0] == []  # ours needs no bwrap
    finally:
        sandbox_module._bwrap_works.cache_clear()


def test_a_file_spec_outside_the_working_folder_verifies_in_the_sandbox(tmp_path):
    # The sandbox binds the spec's file folder read-only (and nothing else of it): the worker loads it there.
    stored, root = _stored_entry(tmp_path)
    folder = tmp_path / "my agents"
    folder.mkdir()
    (folder / "lg_box_helper.py").write_text("from langgoal_envs.agents import RandomAgent\n")
    (folder / "lg_box_agent.py").write_text("from lg_box_helper import RandomAgent\n\n"
                                            "def make(action_space):\n    return RandomAgent(action_space)\n")
    spec = f"{folder / 'lg_box_agent.py'}:make"
    assert str(folder) in sandbox_for(spec, None, privileged=False).paths
    problems, record = board.verify(stored, spec, root, protocol=SMALL, progress=False)
    assert problems == [] and record is not None

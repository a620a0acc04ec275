"""LangGoal reference agents: ACTRCE-DQN, DQN and GA-A3C (PyTorch), goal encoders and appendix C's networks.

Train with ``langgoal-train`` (:mod:`langgoal_baselines.cli`); the algorithms
are in the registry :mod:`langgoal_baselines.algorithms` (:mod:`~langgoal_baselines.dqn`,
:mod:`~langgoal_baselines.a3c`), their settings in the torch-free
:mod:`langgoal_baselines.config`; trained agents load with
:func:`langgoal_baselines.agent.load_agent` or through the ``langgoal.agents``
entry points (``actrce-dqn``, ``dqn``, ``a3c``).
"""

__version__ = "0.1.0"

"""LangGoal reference agents: ACTRCE-DQN and DQN (PyTorch), goal encoders and appendix C's networks.

Train with ``langgoal-train`` (:mod:`langgoal_baselines.cli`); the algorithm
is :mod:`langgoal_baselines.dqn`; trained agents load with
:func:`langgoal_baselines.agent.load_agent` or through the ``langgoal.agents``
entry points (``actrce-dqn``, ``dqn``).
"""

__version__ = "0.1.0"

"""ViZDoom language rooms (ACTRCE appendix B): "Go to the ..." in a first-person Doom room.

Modules, top to bottom: :mod:`~langgoal_envs.doom.objects` (the 18 classes and
their attributes), :mod:`~langgoal_envs.doom.language` (grammar, splits,
teacher rules), :mod:`~langgoal_envs.doom.rooms` (which objects, where),
:mod:`~langgoal_envs.doom.wad` (the map, built at run time),
:mod:`~langgoal_envs.doom.game` (the engine process), :mod:`~langgoal_envs.doom.hud`,
:mod:`~langgoal_envs.doom.env`, :mod:`~langgoal_envs.doom.vector`,
:mod:`~langgoal_envs.doom.expert`, :mod:`~langgoal_envs.doom.bench`.
Importing this package does not import ViZDoom (the optional extra ``doom``);
the engine modules do.
"""

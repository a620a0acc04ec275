"""Diagnostic runs: A) compose env, reach-goal singletons only; B) compose net on KGW-Single."""
import sys, torch
import gymnasium as gym
import langgoal_envs
from langgoal_baselines import dqn, agent, networks, encoders
from langgoal_baselines.dqn import Config, train

which, frames, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
extra = dict(a.split("=") for a in sys.argv[4:])
if which == "A":
    gym.register("Diag/Compose-Reach-v0", entry_point="langgoal_envs.kgw.env:KrazyGridEnv",
                 vector_entry_point=gym.spec("LangGoal/KGW-Compose-v0").vector_entry_point,
                 kwargs={"variant": "compose", "n_lava": 3, "instructions": ["Reach red goal", "Reach blue goal", "Reach green goal"]})
    env_id = "Diag/Compose-Reach-v0"
elif which == "B":
    class NoHist(networks.KGWComposeNet):
        def forward(self, image, goal, history=None):
            if history is None:
                history = torch.zeros(image.shape[0], 6)
            return super().forward(image, goal, history)
    def build(env_id, enc, instructions=None):
        language, kind, n = agent.env_info(env_id)
        table = encoders.InstructionTable(language, instructions)
        return NoHist(encoders.make_encoder(enc, table, 80, compositional=True), n), table
    dqn.build_network = build
    env_id = "LangGoal/KGW-Single-v0"
else:
    env_id = which
if extra.pop("know_all", None):
    from langgoal_envs.teachers import Knowledgeable, Discouraging
    dqn.teacher_group = lambda name: (Knowledgeable(k=None), Discouraging(k=1))
    print("teachers: knowledgeable all + discouraging 1")
cfg = Config(env_id=env_id, algo="actrce", encoder="gru", total_frames=frames, seed=0, eval_every=50000, threads=1,
             **{k: type(getattr(Config, k))(v) for k, v in extra.items()})
print(train(cfg, out, progress=False))

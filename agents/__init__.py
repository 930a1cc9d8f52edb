"""The learners of the wildfire game, by job (the data flow: game -> envs -> learners -> runs):

- ``learners/``: the multi-agent game reduced to SB3 learners (``Trainer`` base; ``single``:
  shared or central, ``separate``: one PPO per agent, ``best_response``: one agent's PPO against
  the others' frozen policies), algorithms, training callbacks;
- ``envs/``: SB3 VecEnvs over the game (the fast batched path, SuperSuit over PettingZoo, one
  agent's view with the others frozen);
- ``networks/``: the policies SB3 trains (the paper's one-hot MLP, the torus CNN);
- ``kernels/``: the CPU speed layers behind the networks (README.md there);
- ``inference/``: joint policies for evaluation (weights-only format, MLP actors, baselines, export);
- ``hyperparams/``: ``ppo.yml`` and its loading; ``run_folder.py``: where a run lives;
- ``train.py``: the training command (``python -m agents.train``).
"""

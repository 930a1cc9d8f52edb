# Presets of the main job (`wildfire-spoa run`). Every value can be overridden by a flag.
# timesteps are agent-steps? No: SB3 timesteps of the learner, i.e. env-steps x agents for the
# shared learner; see agents/hyperparams/ppo.yml for what one timestep means per sharing mode.
quick:
  description: finishes in about 30 minutes on a 2-core machine (training of MG and MMDP side by side)
  hyperparams: quick
  timesteps: 2000000
  episodes: 100
  seeds: [0]
  metrics_episodes: 50
long:
  description: about 2 hours on a 2-core machine
  hyperparams: quick
  timesteps: 8000000
  episodes: 500
  seeds: [0]
  metrics_episodes: 200
paper:
  description: the paper's protocol (20M steps, 5000 episodes per state; Sec. V.B)
  hyperparams: default
  timesteps: 20000000
  episodes: 5000
  seeds: [0, 1, 2]
  metrics_episodes: 500
tiny:
  description: a smoke test of every phase in about a minute (for tests; the agents learn nothing)
  hyperparams: default
  timesteps: 2048
  episodes: 4
  seeds: [0]
  metrics_episodes: 2

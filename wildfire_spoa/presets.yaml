# Presets of the main job (`wildfire-spoa run`). Every value can be overridden by a flag.
#   block:       the block of agents/hyperparams/ppo.yml the learners use (agents.train --block), or
#                one per setting ({mg: ..., mmdp: ...}); --block sets both
#   timesteps:   agent-steps of training per run (agents.train -n), or
#   game_steps:  game-steps per run, times the scenario's agents (RLlib's count, as the paper's 20M)
#   pairing:     single (sPoA from the lowest seed's pair, the paper's protocol) or pooled (per-state
#                worst MG and best MMDP over seeds)
#   episodes:    Monte Carlo episodes per initial fire (M) for each policy
#   seeds:       training seeds per setting (the report takes the worst MG / best MMDP per state)
#   mmdp_seeds:  the MMDP side's seeds where it needs fewer (one good team is the optimum's estimate);
#                absent: seeds
#   behaviour_episodes: episodes per policy for the behaviour metrics at the states of highest and
#                lowest sPoA
#   save_freq:   checkpoint interval in agent-steps (a killed run loses at most this much)
#   nashgap_share: the MG runs' Nash gap (evaluation.trust.nashgap), run before the report: candidate best
#                responses per agent trained for this share of the agent's own training; 0 or absent: none
#   nashgap_params: -params overrides of the best responses' settings (agents/hyperparams/best_response.yml)
#   nashgap_episodes: Monte Carlo episodes per fire of the Nash gap's evaluations; absent: episodes
#   control:     also train and evaluate each scenario's w = 1 control (separate networks on the team
#                reward, scenario <name>-w1.0): the report splits sPoA into the price of self-interest
#                and of learning apart; absent: false
#   train_args:  extra flags passed to agents.train as they are
quick:
  description: 20 to 30 minutes on a 2-core machine, by the machine (MG and MMDP side by side, both warm-started from the greedy firefighter; the MG side's Nash gap)
  block: {mg: warm-mg, mmdp: warm}
  timesteps: 4000000
  episodes: 200
  seeds: [0]
  pairing: pooled
  behaviour_episodes: 100
  save_freq: 500000
  nashgap_share: 0.1
  nashgap_episodes: 100
  train_args: []
long:
  description: 1.75 to 2.5 hours on a 2-core machine with native bfloat16 (AVX512-BF16 or AMX), 2.5 to 3.5 hours without, by the machine (MG and MMDP side by side, both warm-started from the greedy firefighter, bfloat16 hidden products, target_kl; the MG side's Nash gap)
  block: {mg: warm-mg, mmdp: warm}
  timesteps: 38000000
  episodes: 1000
  seeds: [0]
  pairing: pooled
  behaviour_episodes: 500
  save_freq: 500000
  nashgap_share: 0.1
  nashgap_episodes: 200
  control: true
  train_args: []
paper:
  description: the paper's protocol (20M game-steps, 5000 episodes per state, sPoA from one pair, 3 seeds for Fig. 4; Sec. V.B); days on a 2-core machine
  block: default
  game_steps: 20000000
  pairing: single
  episodes: 5000
  seeds: [0, 1, 2]
  behaviour_episodes: 500
  save_freq: 1000000
  control: true
  train_args: []
tiny:
  description: a smoke test of every phase in a minute or two (the agents learn nothing; for tests)
  block: {mg: quick, mmdp: warm}
  timesteps: 1024
  episodes: 4
  seeds: [0]
  pairing: pooled
  behaviour_episodes: 4
  save_freq: 512
  nashgap_share: 0.5
  nashgap_params: ["n_envs:4", "n_steps:32", "batch_size:64"]
  nashgap_episodes: 2
  train_args: ["--n-envs", "4", "-params", "n_steps:32", "batch_size:64", "n_epochs:1",
               "warm_start:{expert: greedy, settings: [mmdp], games: 2, rounds: 1, epochs: 1, batch_size: 64, learning_rate: 0.001}"]

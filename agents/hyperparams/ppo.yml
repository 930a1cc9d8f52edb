# PPO hyperparameters, rl-zoo style. Blocks: `default` (the paper's Table 2 mapped onto SB3's
# PPO), optional `<scenario>/<setting>` blocks picked automatically, and named presets picked
# with --preset (`authors`, `quick`). Later blocks update earlier ones; -params key:value last.
#
# Keys besides SB3's PPO arguments: n_timesteps (agent-steps, i.e. SB3 num_timesteps of the
# shared learner: games x agents x steps), n_envs (parallel games; slots = n_envs x agents),
# batch_size: full (one minibatch over the whole rollout, see below).
#
# Table 2 -> SB3:
# - clip 0.3 -> clip_range; entropy 0.01 -> ent_coef; GAE 0.95 -> gae_lambda; Adam eps 1e-5 ->
#   policy_kwargs.optimizer_kwargs.eps; lr 5e-4; 10 epochs -> n_epochs; value coef 1 -> vf_coef.
# - "batch size 128": in MARLlib (the authors' framework) the batch is counted in whole
#   episodes (batch_episode = 128), i.e. RLlib's train_batch_size = 128 x episode_limit (100) =
#   12,800 steps per agent per iteration, and "number of mini batches 1" makes that whole batch
#   one SGD minibatch. Here: n_envs 128 games x n_steps 100 per rollout (12,800 steps per agent;
#   the shared learner sees N x that) and batch_size: full. SB3 does not cut rollouts at episode
#   boundaries; with auto-reset the number of samples matches, the episode alignment does not.
# - "KL coefficient 0.2": RLlib's adaptive KL penalty added to the loss (initial coefficient
#   0.2, adapted towards kl_target 0.01). SB3's PPO has no KL penalty; its target_kl is an early
#   stop of the epochs, a different mechanism. Chosen: no KL term (target_kl: null); the clip
#   already bounds the update. Set target_kl with -params to approximate it.
# - "value function clip parameter 20": RLlib clamps the squared value error at 20
#   (vf_clip_param), which only caps the critic's gradient for huge errors. SB3's clip_range_vf
#   clips the change of the value prediction around the old one, which is not the same thing;
#   chosen: clip_range_vf: null (no clipping), since returns here are bounded (about -100 at
#   the very worst) and the cap rarely binds.
# - net obs-256-256-actions Tanh: net_arch [256, 256] for both the policy and the (separate)
#   value net as SB3 builds them, activation tanh. Table 2 says "random (standard normal)"
#   initialisation; SB3's orthogonal initialisation is kept (ortho_init: true).
# - gamma 0.99 (Sec. V.B).
# - Adam fused: true: torch's fused Adam kernel, the same update rule as the default per-tensor
#   loop, 0.45 ms instead of 4.2 ms per step for these parameters here (1 thread).
# - policy: OneHotMlpPolicy (agents.onehot_linear) is the same network as SB3's MlpPolicy (same
#   parameters, initialisation, state dict, export), with the first policy and value layers
#   computed from the one-hot observation as sums of weight rows, forward and backward; exact
#   (tests/test_agents_sparse.py) and 1.5-1.7x the agent-steps/s of training here, 1 thread
#   (benchmarks/train_throughput.py), so every block uses it. Inputs that are not the game's
#   one-hot observation (the central learner's global state) fall back to the dense product with
#   a warning. policy:MlpPolicy selects the plain dense layers.
default: &paper
  policy: OneHotMlpPolicy
  n_timesteps: 20000000
  n_envs: 128
  n_steps: 100
  batch_size: full
  n_epochs: 10
  learning_rate: 5.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.3
  clip_range_vf: null
  ent_coef: 0.01
  vf_coef: 1.0
  max_grad_norm: 0.5
  normalize_advantage: true
  target_kl: null
  policy_kwargs: &paper_net
    net_arch: [256, 256]
    activation_fn: tanh
    ortho_init: true
    optimizer_kwargs: {eps: 1.0e-5, fused: true}

# The authors' MARLlib test configuration (reference-env.md): entropy 0.05, clip 0.2, MLP
# 128-128, 25M steps; the rest as above.
authors:
  <<: *paper
  n_timesteps: 25000000
  ent_coef: 0.05
  clip_range: 0.2
  policy_kwargs:
    <<: *paper_net
    net_arch: [128, 128]

# Quick preset: many small updates instead of a few huge ones (the paper's 12,800-step batch
# gives 10 gradient steps per 25,600 samples, far too slow for wall-clock minutes here):
# 64 games, 64 steps, 4 minibatches of 2048 (8,192 slots per rollout), 10 epochs. Aimed at
# about 30 minutes on this 2-core machine.
#
# max_grad_norm 10 instead of SB3's 0.5 (RLlib, the paper's framework, clips no gradient by
# default): early value errors are large (returns reach -50), and clipping the joint gradient
# at 0.5 slows the policy's learning. Measured on scenario1 mmdp with this block: healthy
# fraction 0.25 vs 0.17 at 1M agent-steps, 0.31 vs about 0.2 at 1.5M (one seed each).
# learning_rate lin_5e-4 (the paper's 5e-4 decayed linearly to 0 over the run): with a constant
# rate the healthy fraction swung between 0.34 and 0.46 late in the run (approx_kl up to 0.08).
# Final healthy fraction over S0 after 3.5M agent-steps (seed 0, 20 episodes per fire, sampled
# actions, benchmarks/train_quality.py): constant 5e-4: 0.421 +- 0.005; lin_1e-3: 0.435 +- 0.005;
# lin_5e-4: 0.485 +- 0.005. One seed per setting: other seeds may differ by more than the se.
# Re-measured with the numpy hidden layers and fused Adam (other float rounding, so another
# trajectory of seed 0): 0.526 +- 0.005 after 17 min of training (3.5M agent-steps, one core).
quick: &quick
  <<: *paper
  n_timesteps: 3500000
  n_envs: 64
  n_steps: 64
  batch_size: 2048
  max_grad_norm: 10
  learning_rate: lin_5e-4

# A named option beside the paper's MLP: a small convolution over the ego-centric torus
# (agents.torus_cnn: two 3x3 circular convolutions of 8 channels, the second of stride 2, a dense
# layer of 256, then policy and value MLPs of one 256 layer each), trained as the quick preset.
# Select it with --preset conv (or -params policy:TorusCnnPolicy plus these policy_kwargs).
conv:
  <<: *quick
  policy: TorusCnnPolicy
  policy_kwargs:
    <<: *paper_net
    net_arch: [256]
    features_extractor_kwargs: {channels: [8, 8], strides: [1, 2], kernel: 3, features_dim: 256}


# Long preset (the main job's `long`): the quick block plus two levers that fit more agent-steps
# into the same minutes.
# - Hidden layers' products in bfloat16 (agents.bf16_layers; on CPUs with AVX512-BF16, elsewhere
#   it stays float32 with a warning): 1.22x the agent-steps/s of float32 on the shared fast path,
#   1.15x for separate learners (benchmarks/train_throughput.py). The first layers stay exact;
#   saved and exported weights are float32.
# - target_kl 0.02: SB3 stops a rollout's epochs once a minibatch's approx_kl exceeds 1.5 x 0.02.
#   Without it the long run's approx_kl sat at 0.05 to 0.06 for its first half (the quick run's:
#   0.03); with it approx_kl stays at 0.029 and the early-stopped epochs raise the agent-steps/s
#   from 4.3k to 7.8k (MMDP, side by side with MG, first 12M; 6.7k over a 28M run, MG 5.9k
#   against 4.1k) until the decaying learning rate lets all 10 epochs run. The healthy fraction
#   per agent-step was not lower (TensorBoard, last 100 episodes, seed 0: 0.494 vs 0.454 at 5M,
#   0.600 vs 0.595 at 12M). With --algo trpo it is the trust region's size (TRPO's default 0.01).
# - The main job's `long` preset trains 38M agent-steps (wildfire_spoa/presets.yaml, the one
#   place that length is set): what the two levers fit into the 2 hours of the issue, MG's
#   separate learners being the slower side. `agents.train` with this block alone keeps the
#   quick block's n_timesteps unless -n says otherwise.
# Measured, scenario1, seed 0 (benchmarks/train_quality.py, final healthy fraction over S0):
# - this block, 38M agent-steps in 94.4 / 105.6 min (MMDP / MG side by side; the main job 107.3
#   min end to end, killed at 49 min and resumed): 100 episodes x 169 fires: MMDP 0.755 +- 0.001
#   (argmax actions 0.762 +- 0.001), greedy firefighter 0.751 +- 0.001: MMDP beats the script by
#   0.004 (se 0.0018, z 2.2; argmax by 0.011, z 5.7); an unbroken rerun (MMDP 91.4 min): MMDP
#   0.754 +- 0.001 (+0.003, z 1.6), argmax 0.762 +- 0.001; 20 episodes x 169: MG 0.707 +- 0.003;
# - 28M agent-steps in 69.7 / 79.3 min (main job 81.0 min): MMDP 0.747 +- 0.003, a tie with the
#   greedy firefighter's 0.752 +- 0.003 (20 episodes x 169), MG 0.691 +- 0.004;
# - without target_kl, 18M agent-steps in 70 / 73 min (MMDP / MG): MMDP 0.689 +- 0.004;
#   float32 12M in 72 / 77 min: 0.667 +- 0.004.
# Probed and not taken (quick block, 3.5M, TensorBoard last-100 healthy fraction, se about 0.025):
# 8 minibatches of 1024 instead of 4 of 2048: 0.411 vs 0.494 at 3M and 20% slower; lin_2.5e-4:
# 0.413 vs 0.440 at 2M; lin_3e-4 over a 25M run: the same curve as lin_5e-4 over its first 1.75M.
long:
  <<: *quick
  target_kl: 0.02
  policy_kwargs:
    <<: *paper_net
    hidden_dtype: bfloat16

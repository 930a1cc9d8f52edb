# PPO hyperparameters, rl-zoo style: `default` (the paper's Table 2 mapped onto SB3's PPO), optional
# `<scenario>/<setting>` blocks picked automatically, and named blocks picked with --block
# (`authors`, `quick`, `conv`, `long`). Later blocks update earlier ones; -params key:value last.
# Measured figures behind these choices: benchmarks/results.jsonl, shown in docs/benchmarks.md.
default: &paper
  # OneHotMlpPolicy: SB3's MlpPolicy (same parameters, maths, export) with the first layers summed
  # from the one-hot observation and the hidden layers in numpy; exact and faster. MlpPolicy: dense.
  policy: OneHotMlpPolicy
  # training length in agent-steps (games x agents x steps: SB3's count for a shared
  # learner), as the paper's 20M
  n_timesteps: 20000000
  # Table 2's "batch size 128" is MARLlib's 128 whole episodes (x 100 steps): 128 games x 100 steps
  # per rollout, 12,800 steps per agent, as one minibatch (batch_size: full; "1 mini batch")
  n_envs: 128
  n_steps: 100
  batch_size: full
  n_epochs: 10  # Table 2
  learning_rate: 5.0e-4  # Table 2
  gamma: 0.99  # Sec. V.B
  gae_lambda: 0.95  # Table 2
  clip_range: 0.3  # Table 2
  # RLlib's vf_clip_param 20 caps the squared value error; SB3's clip_range_vf clips the change of
  # the prediction instead, another thing: left off (returns here are bounded, the cap rarely binds)
  clip_range_vf: null
  ent_coef: 0.01  # Table 2
  vf_coef: 1.0  # Table 2
  max_grad_norm: 0.5  # SB3's default (RLlib clips none; see quick)
  normalize_advantage: true  # SB3's default
  # RLlib's adaptive KL penalty (0.2, towards kl 0.01) has no SB3 equal (SB3's target_kl stops the
  # epochs instead): no KL term, the clip bounds the update; -params target_kl:... to approximate it
  target_kl: null
  # behaviour cloning of a scripted expert before PPO (agents.learners.warm_start); null: off
  warm_start: null
  policy_kwargs: &paper_net
    net_arch: [256, 256]  # Table 2: obs-256-256-actions, separate policy and value nets
    activation_fn: tanh  # Table 2
    # SB3's orthogonal initialisation kept in place of Table 2's "random (standard normal)"
    ortho_init: true
    # Adam eps 1e-5 (Table 2); fused: torch's fused kernel, the same update rule, faster per step
    optimizer_kwargs: {eps: 1.0e-5, fused: true}

# The authors' MARLlib test configuration (reference-env.md); the rest as `default`.
authors:
  <<: *paper
  n_timesteps: 25000000  # the authors' length
  ent_coef: 0.05  # the authors' entropy coefficient
  clip_range: 0.2  # the authors' clip
  policy_kwargs:
    <<: *paper_net
    net_arch: [128, 128]  # the authors' MLP 128-128

# Many small updates instead of a few huge ones, for wall-clock minutes on 2 cores (the paper's
# 12,800-step batch gives few gradient steps per sample).
quick: &quick
  <<: *paper
  # the length for agents.train alone; the main job's presets set their own (presets.yaml)
  n_timesteps: 3500000
  # 64 games x 64 steps (8,192 slots per rollout with 2 agents), 4 minibatches of 2048, 10 epochs
  n_envs: 64
  n_steps: 64
  batch_size: 2048
  # RLlib, the paper's framework, clips no gradient; early value errors are large and clipping the
  # joint gradient at 0.5 slowed the policy's learning
  max_grad_norm: 10
  # the paper's 5e-4 decayed linearly to 0: a constant rate left the healthy fraction swinging late
  learning_rate: lin_5e-4

# A named option beside the paper's MLP (--block conv): a small convolution over the ego-centric
# torus (agents.networks.torus_cnn), trained as `quick`.
conv:
  <<: *quick
  policy: TorusCnnPolicy
  policy_kwargs:
    <<: *paper_net
    net_arch: [256]  # policy and value MLPs of one 256 layer each after the extractor
    # two 3x3 circular convolutions of 8 channels (the second of stride 2), a dense layer of 256
    features_extractor_kwargs: {channels: [8, 8], strides: [1, 2], kernel: 3, features_dim: 256}


# The main job's `long` preset: `quick` plus two levers that fit more agent-steps into the same
# minutes. Its length is set in wildfire_spoa/presets.yaml only; `agents.train` with this block
# alone keeps quick's n_timesteps unless -n says otherwise.
long:
  <<: *quick
  # SB3 stops a rollout's epochs once a minibatch's approx_kl exceeds 1.5 x target_kl: fewer
  # epochs early, no loss per agent-step; with --algo trpo it is the trust region's size
  target_kl: 0.02
  policy_kwargs:
    <<: *paper_net
    # hidden products in bfloat16 with float32 weights (agents.kernels.bf16_layers); faster on CPUs
    # with AVX512-BF16, float32 with a warning elsewhere; the first layers stay exact
    hidden_dtype: bfloat16

# The main job's MMDP team in the `quick` preset: `long`'s levers, a warm start by behaviour
# cloning of the greedy firefighter (valid for the optimum side: V* is at least the expert's
# value), then PPO that fine-tunes the clone instead of unlearning it: the paper's large rollouts
# (128 games x 100 steps), a small decaying rate, no entropy bonus and a tight target_kl.
warm: &warm
  <<: *quick
  n_envs: 128
  n_steps: 100
  batch_size: 6400  # 4 minibatches per epoch of the 25,600-slot rollout (2 agents)
  learning_rate: lin_1e-4
  ent_coef: 0.0
  target_kl: 0.01
  policy_kwargs:
    <<: *paper_net
    hidden_dtype: bfloat16
  warm_start: &greedy_clone
    expert: greedy
    settings: [mmdp]  # the MG side starts from scratch here (a clone can bias the equilibrium found)
    games: 1024  # games of expert play recorded (about 35,000 steps x 2 agents)
    rounds: 1  # DAgger rounds after the first (1: plain behaviour cloning)
    epochs: 40
    batch_size: 1024
    learning_rate: 1.0e-3

# `warm` on both sides: each MG agent, and each agent of the w = 1 control, cloned from the greedy
# firefighter into its own network, then fine-tuned by PPO on its own reward. A clone can select
# which equilibrium the MG side finds: the main job takes this block for MG runs only with their
# Nash gap measured (--nashgap-share > 0), and the report says how each MG run began.
warm-mg:
  <<: *warm
  warm_start:
    <<: *greedy_clone
    settings: [mmdp, mg]

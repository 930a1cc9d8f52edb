# PPO settings of the Nash gap's best responses (evaluation.trust.best_responses), one block per
# kind of candidate. They are chosen for a best response against frozen partners and are not the
# tested run's: only its network (policy, policy_kwargs) and its discount (gamma) carry over, so a
# warm start fits the network and the best response maximises the return that the gap measures.
# -params overrides apply last. What they recover: benchmarks/nashgap_power.py.
default: &common
  # 128 whole games per rollout (128 x 100 steps of agent i), 2 minibatches of 6400: an agent's own
  # reward is sparse and noisy, and smaller rollouts (32 x 64) left the policy drifting downhill
  n_envs: 128
  n_steps: 100
  batch_size: 6400
  gae_lambda: 0.95
  clip_range: 0.2
  clip_range_vf: null
  vf_coef: 1.0
  max_grad_norm: 0.5
  normalize_advantage: true
  warm_start: null

# From the agent's own policy: a small constant rate with a KL stop, so that fine-tuning improves
# the policy it starts from instead of unlearning it first (1e-3 gained nothing), no entropy bonus
# to pull it back out; the optimiser starts fresh (agents.learners.best_response).
finetune: &finetune
  <<: *common
  n_epochs: 4
  learning_rate: 3.0e-4
  ent_coef: 0.0
  target_kl: 0.02

# From the agent's own policy at a third of that rate: near a converged policy the first updates at
# finetune's rate lose more than a small gain is worth, so this one keeps its start and finds small
# gains; finetune travels further, towards large ones (record `nashgap fine-tune rate`).
finetune_slow:
  <<: *finetune
  learning_rate: 1.0e-4

# From the MMDP team's shared network (its actor and value, trained on the team reward): the same
# fine-tuning, towards agent i's own reward.
mmdp:
  <<: *finetune

# From a fresh network: the paper's rate and epochs with its entropy bonus, to explore first.
scratch:
  <<: *common
  n_epochs: 10
  learning_rate: 5.0e-4
  ent_coef: 0.01
  target_kl: null

"""The on-policy algorithms ``--algo`` offers, and which reductions each fits."""

from __future__ import annotations

ALGOS = ("ppo", "trpo", "maskable_ppo", "recurrent_ppo")
SHARINGS = ("shared", "separate", "central")
DEFAULT_SHARING = {"mg": "separate", "mmdp": "shared"}  # the paper's reductions
VEC_ENVS = ("fast", "supersuit")  # the batched simulator's own VecEnv, or SuperSuit over PettingZoo

# (algo, sharing) pairs that cannot work, with the reason
_UNSUPPORTED = {
    ("recurrent_ppo", "separate"): "the lockstep loop drives MLP policies and SB3's RolloutBuffer; "
    "RecurrentPPO needs its own LSTM-state buffer",
    (
        "maskable_ppo",
        "separate",
    ): "the lockstep loop does not pass action masks; use --sharing shared or central",
}


class AlgoError(ValueError):
    """An algorithm / reduction combination is invalid."""


def check_combination(algo: str, sharing: str, setting: str) -> None:
    """Fail before training when ``algo`` cannot drive ``sharing`` (or the setting forbids it)."""
    if algo not in ALGOS:
        raise AlgoError(f"--algo = {algo!r} is invalid: one of {list(ALGOS)}")
    if sharing not in SHARINGS:
        raise AlgoError(f"--sharing = {sharing!r} is invalid: one of {list(SHARINGS)}")
    if sharing == "central" and setting != "mmdp":
        raise AlgoError(
            "--sharing central is invalid with --setting mg: a central learner maximises one "
            "reward, the MMDP's social reward; use --setting mmdp"
        )
    why = _UNSUPPORTED.get((algo, sharing))
    if why:
        raise AlgoError(f"--algo {algo} with --sharing {sharing} is not supported: {why}")


def algo_class(algo: str) -> type:
    """The SB3 / sb3-contrib class of ``algo``."""
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "trpo":
        from sb3_contrib import TRPO

        return TRPO
    if algo == "maskable_ppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    raise AlgoError(f"--algo = {algo!r} is invalid: one of {list(ALGOS)}")


def policy_for(algo: str, name: str, sharing: str = "shared"):
    """The policy (class or SB3 name) for ``algo``: recurrent and maskable PPO bring their own;
    ``OneHotMlpPolicy`` serves ego-centric observations, so a central learner (global state)
    gets the same network as SB3's ``MlpPolicy``."""
    if algo == "recurrent_ppo":
        return "MlpLstmPolicy"
    if algo == "maskable_ppo":
        return "MlpPolicy"
    if name == "OneHotMlpPolicy":
        if sharing == "central":
            return "MlpPolicy"
        from ..networks.onehot_mlp import OneHotMlpPolicy

        return OneHotMlpPolicy
    if name == "TorusCnnPolicy":
        from ..networks.torus_cnn import TorusCnnPolicy

        return TorusCnnPolicy
    return name


def check_policy(algo: str, sharing: str, policy: str) -> None:
    """Fail before training when ``policy`` cannot serve ``algo`` / ``sharing``."""
    if policy == "TorusCnnPolicy":
        if algo not in ("ppo", "trpo"):
            raise AlgoError(f"policy TorusCnnPolicy is invalid with --algo {algo}: it serves ppo and trpo")
        if sharing == "central":
            raise AlgoError(
                "policy TorusCnnPolicy is invalid with --sharing central: the global state is not an "
                "ego-centric grid; use --sharing shared or separate"
            )


def buffer_for(algo: str, policy) -> dict:
    """Extra model keywords for ``policy`` (from ``policy_for``): ``OneHotMlpPolicy`` under PPO and
    TRPO gets the rollout buffer that extracts its one-hot CSR once per rollout and hands
    minibatches nothing else (``agents.kernels.rollout_buffer``, ``dense_obs=False``)."""
    if algo in ("ppo", "trpo") and getattr(policy, "__name__", policy) == "OneHotMlpPolicy":
        from ..kernels.rollout_buffer import OneHotRolloutBuffer

        return {"rollout_buffer_class": OneHotRolloutBuffer, "rollout_buffer_kwargs": {"dense_obs": False}}
    return {}

"""Helpers shared by several test modules: ``from helpers import ...`` (see ``conftest.py``).

- ``observations``: one-hot observations of random play (fresh, mid-episode and late states).
- ``close``: float32 comparison relative to the compared tensor's scale.
- ``make_policy``: an SB3 actor-critic policy of the paper's shape on the game's spaces.
- ``const``: a zero-variance returns table (every episode equals the state's value).
- ``fake_run``: a run folder holding a small random weights-only policy and its game.
- ``TINY_HP``: the smallest hyperparameter overrides that still train (2 games x 16 steps).
- ``TINY_TRAIN``, ``TINY_JOB``: the tiny preset's training flags and the main job's tiny flags.
- ``train_cli``: a short ``agents.train`` run of scenario1 into a folder.
- ``fake_eval``, ``run_eval``: a finished evaluation folder holding given returns (of a run's setting).
- ``killed``: raises ``KeyboardInterrupt``; monkeypatched in to stop a job midway.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from agents.inference.policy_format import save_policy
from agents.run_folder import EVAL_DIR, GAME, seed_folder
from agents.train import main as train_main
from evaluation.montecarlo.folder_names import EPISODES_FILE, EVAL_FILE, VALUES_FILE
from evaluation.montecarlo.hoeffding import return_range
from evaluation.montecarlo.store import EVAL_FORMAT, value_table
from wildfire import BatchedWildfire, GameConfig, load_scenario
from wildfire.files import atomic_save_npz

TINY_HP = ["n_envs:2", "n_steps:16", "batch_size:16", "n_epochs:1"]
# agents.train flags of the tiny preset's learners (4 games, rollouts of 32 steps, one epoch)
TINY_TRAIN = ["--n-envs", "4", "-params", "n_steps:32", "batch_size:64", "n_epochs:1"]
TINY_JOB = ["--preset", "tiny", "--no-progress"]  # the main job's smoke-test preset
SMALL_PARAMS = ["n_steps:16", "batch_size:64", "n_epochs:2"]


def observations(name: str, setting: str, games: int = 24, steps: int = 45, seed: int = 0) -> np.ndarray:
    """Observations (games x agents x steps-sampled, D) of random play: fresh, mid-episode and
    late states (many burnt trees, t > 0), auto-reset so several episodes mix."""
    cfg = load_scenario(name, setting=setting)
    sim = BatchedWildfire(cfg, games, seed=seed, autoreset=True)
    rng = np.random.default_rng(seed + 1)
    out = [sim.obs.reshape(-1, cfg.obs_size).copy()]
    for s in range(steps):
        sim.step(rng.integers(0, 5, (games, cfg.n_agents)))
        if s % 9 == 8:
            out.append(sim.obs.reshape(-1, cfg.obs_size).copy())
    return np.concatenate(out)


def close(a: torch.Tensor, b: torch.Tensor) -> None:
    """``|a - b| <= 1e-5 |b| + 1e-5 max|b|``: float32 rounding of sums taken in another order."""
    scale = b.abs().max().item()
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5 * max(scale, 1e-12))


def make_policy(cls, obs_size: int, seed: int = 0, **kwargs):
    """``cls`` (an SB3 ActorCriticPolicy) with net_arch [256, 256], tanh, seeded initialisation."""
    torch.manual_seed(seed)
    space = gym.spaces.Box(0.0, 1.0, (obs_size,), np.float32)
    return cls(
        space, gym.spaces.Discrete(5), lambda _: 5e-4, net_arch=[256, 256], activation_fn=nn.Tanh, **kwargs
    )


def const(values, m: int = 3) -> np.ndarray:
    """Returns table whose every episode equals the state's value (zero variance)."""
    return np.repeat(np.asarray(values, float)[:, None], m, axis=1)


def fake_run(folder: Path, cfg: GameConfig, seed: int = 0, kind: str = "separate") -> Path:
    """A trained-run folder with small random networks (obs-16-16-5, one per agent for
    ``separate``, one for ``shared``) and its ``game.json``."""
    g = torch.Generator().manual_seed(seed)
    sizes = [cfg.obs_size, 16, 16, 5]
    names = [f"agent{i}" for i in range(cfg.n_agents)] if kind == "separate" else ["shared"]
    nets = {
        name: [
            (torch.randn(o, k, generator=g) * 0.05, torch.zeros(o))
            for k, o in zip(sizes[:-1], sizes[1:], strict=True)
        ]
        for name in names
    }
    save_policy(folder, kind, nets, cfg.n_agents, cfg.obs_size, [16, 16])
    (folder / GAME).write_text(json.dumps(cfg.to_dict()))
    return folder


def train_cli(folder: Path, *extra: str, save_freq: int = 256, params: list[str] = SMALL_PARAMS) -> None:
    """``python -m agents.train`` on scenario1 with 4 games into ``folder``; must succeed."""
    args = [
        "--scenario",
        "scenario1",
        "-f",
        str(folder),
        "--n-envs",
        "4",
        "--save-freq",
        str(save_freq),
        *extra,
        "-params",
        *params,
    ]
    assert train_main(args) == 0


def killed(*args, **kwargs) -> None:
    """Stand-in for a step of a job that is killed there (Ctrl-C)."""
    raise KeyboardInterrupt


C2 = np.array([[7, 7], [10, 8]])  # the states of ``fake_eval``'s folders


def fake_eval(folder: Path, cfg: GameConfig, returns, policy: dict, seed: int = 0) -> Path:
    """A finished evaluation folder holding the given (S, M) returns at the states C2[:S]."""
    r = np.asarray(returns, dtype=np.float32)
    centers = C2[: r.shape[0]]
    folder.mkdir(parents=True, exist_ok=True)
    zeros = np.zeros(r.shape, np.int16)
    term = np.ones(r.shape, bool)
    atomic_save_npz(
        folder / EPISODES_FILE,
        returns=r,
        burnt=zeros,
        length=zeros,
        terminated=term,
        centers=centers.astype(np.int16),
    )
    value_table(centers, r, zeros, zeros, term).to_csv(folder / VALUES_FILE, index=False)
    meta = {
        "format": EVAL_FORMAT,
        "scenario": cfg.name,
        "game": cfg.to_dict(),
        "policy": policy,
        "episodes": r.shape[1],
        "seed": seed,
        "batch_size": 4096,
        "deterministic": False,
        "gamma": cfg.gamma,
        "return_range": return_range(cfg),
        "states": centers.tolist(),
        "complete": True,
    }
    (folder / EVAL_FILE).write_text(json.dumps(meta))
    return folder


def run_eval(runs: Path, scenario: str, setting: str, seed: int, returns, **cfg_changes) -> Path:
    cfg = load_scenario(scenario, setting=setting.split("-")[0], **cfg_changes)
    policy = {"type": "run", "name": f"{setting}/seed{seed}", "setting": setting.split("-")[0]}
    return fake_eval(runs / scenario / setting / seed_folder(seed) / EVAL_DIR, cfg, returns, policy)

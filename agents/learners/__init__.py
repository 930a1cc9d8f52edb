"""The learners: the multi-agent game reduced to SB3 learners (shared, separate, central)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # importing the package stays light (no SB3, no torch) for its constants in .algos
    from wildfire import GameConfig

    from .base import Trainer


def make_trainer(
    config: GameConfig,
    hp: dict[str, Any],
    sharing: str,
    algo: str = "ppo",
    seed: int = 0,
    device: str = "cpu",
    tensorboard_log: str | None = None,
    verbose: int = 0,
    vec_env: str = "fast",
) -> Trainer:
    """The trainer of a reduction: ``separate`` (one learner per agent: batched as a team for PPO
    over MLP policies, else in lockstep), ``shared`` or ``central``."""
    if sharing == "separate":
        if vec_env != "fast":
            raise ValueError(f"vec_env = {vec_env!r} is invalid with sharing 'separate': 'fast'")
        from .separate import SeparateTrainer
        from .team import TeamTrainer, serves

        cls = TeamTrainer if serves(algo, hp["policy"]) else SeparateTrainer
        return cls(
            config, hp, algo=algo, seed=seed, device=device, tensorboard_log=tensorboard_log, verbose=verbose
        )
    from .single import SingleTrainer

    return SingleTrainer(
        config,
        hp,
        sharing=sharing,
        algo=algo,
        seed=seed,
        device=device,
        tensorboard_log=tensorboard_log,
        verbose=verbose,
        vec_env=vec_env,
    )


def load_trained(folder: str | Path, n_envs: int = 2, states: str | Path | None = None) -> Trainer:
    """A run's trainer rebuilt from its ``config.json`` and ``game.json``, its models' states
    loaded from ``states`` (default: the run's final ones; a checkpoint folder for a step on the
    way; safetensors + JSON: nothing unpickled). A run kept in ``results/models`` (networks without
    their optimisers' state) loads its networks. ``n_envs`` games are enough to read the networks;
    the run's own count matters only to train on."""
    import json
    import warnings

    from wildfire import config_from_dict

    from ..run_folder import CONFIG, GAME
    from .model_state import networks_only

    folder = Path(folder)
    conf = json.loads((folder / CONFIG).read_text())
    cfg = config_from_dict(json.loads((folder / GAME).read_text()))
    hp = {**conf["hyperparams"], "n_envs": int(n_envs)}
    with warnings.catch_warnings():  # SB3's batch-size advice is about training on these few games
        warnings.filterwarnings(
            "ignore", message="You have specified a mini-batch size", category=UserWarning
        )
        trainer = make_trainer(
            cfg,
            hp,
            conf["sharing"],
            conf.get("algo", "ppo"),
            int(conf.get("seed", 0)),
            vec_env=conf.get("vec_env", "fast"),
        )
    where = folder if states is None else Path(states)
    # a run kept in results/models holds its networks without their optimisers' moments
    kept = any(networks_only(where / name) for name in trainer.model_names())
    trainer.load(where, optimisers=not kept)
    return trainer


__all__ = ["Trainer", "load_trained", "make_trainer"]

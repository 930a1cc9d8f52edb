"""``Trainer``: what every reduction of the game to SB3 learners shares.

A trainer owns one or more SB3 models over one VecEnv of the game and counts ``agent_steps``
(games x agents x steps) whatever the reduction. This base owns saving, loading, resuming,
exporting to the weights-only format and the in-memory joint policy, once; a reduction says how
it builds its models and how it learns (``single.SingleTrainer``: one learner, shared or central;
``separate.SeparateTrainer``: one learner per agent in lockstep).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from wildfire import GameConfig
from wildfire.files import atomic_write

from ..inference.export import export_policy, joint_policy
from ..run_folder import CHECKPOINT_STATE
from .algos import algo_class
from .callbacks import WildfireStatsCallback
from .model_state import load_model_state, save_model_state


def atomic_save_zip(model, path: Path) -> None:
    """SB3's own ``model.save`` to a temporary ``.part.zip`` file, then rename (for SB3 users; this
    toolkit never loads such a zip: SB3's ``load`` unpickles its entries)."""
    atomic_write(path, model.save, suffix=".zip")


class Trainer:
    """Save / load / resume / export for a list of SB3 models (``models``, one state each)."""

    sharing: str  # shared | separate | central: the reduction, and the exported policy's kind

    def __init__(self, config: GameConfig, hp: dict[str, Any], algo: str, seed: int) -> None:
        self.config, self.hp, self.algo, self.seed = config, hp, algo, seed
        self.cls = algo_class(algo)
        self.models: list = []
        self.stats: WildfireStatsCallback

    # --- what a reduction defines ---------------------------------------------------------------
    @property
    def agent_steps(self) -> int:
        """Agent-steps trained so far (all agents together)."""
        raise NotImplementedError

    def learn(self, total_agent_steps: int, callbacks: list[BaseCallback] = ()) -> None:
        """Train until ``total_agent_steps`` (continuing the step count)."""
        raise NotImplementedError

    def model_names(self) -> list[str]:
        """The file stem of each model, in ``models`` order (``model``, ``agent{i}``...)."""
        raise NotImplementedError

    # --- shared by every reduction ----------------------------------------------------------------
    def save(self, folder: Path) -> None:
        """Each model's state (``<name>.safetensors`` + ``<name>.json``: weights, optimiser state,
        step counts), each file written atomically."""
        folder.mkdir(parents=True, exist_ok=True)
        for m, name in zip(self.models, self.model_names(), strict=True):
            save_model_state(m, folder / name)

    def save_sb3_zips(self, folder: Path) -> None:
        """SB3's own ``<name>.zip`` of each model, for SB3 users (never read back here)."""
        for m, name in zip(self.models, self.model_names(), strict=True):
            atomic_save_zip(m, folder / f"{name}.zip")

    def load(self, folder: Path, device: str = "cpu", optimisers: bool = True) -> None:
        """Load the states saved in ``folder`` into the models this trainer built from its config
        (nothing is unpickled: ``model_state``); ``optimisers=False`` the networks alone, the
        models' optimisers left fresh."""
        for m, name in zip(self.models, self.model_names(), strict=True):
            load_model_state(m, folder / name, optimisers=optimisers)

    def resume(self, checkpoint: Path, device: str = "cpu") -> None:
        """Continue from a checkpoint folder: its models and its episode-statistics windows."""
        self.load(checkpoint, device=device)
        state = json.loads((checkpoint / CHECKPOINT_STATE).read_text())
        if "stats" in state:
            self.stats.load_state_dict(state["stats"])

    @property
    def exportable(self) -> bool:
        """Whether the weights-only format holds this run's policy (not recurrent ones)."""
        return self.algo != "recurrent_ppo"

    def _meta(self) -> dict:
        mask = {"action_mask": "walls"} if self.algo == "maskable_ppo" else {}  # as in training
        return {"algo": self.algo, **mask}

    def export(self, folder: Path) -> Path | None:
        """``policy.json`` + ``policy.safetensors``; None where the format cannot hold the policy."""
        if not self.exportable:
            return None
        return export_policy(folder, self.sharing, [m.policy for m in self.models], self.config, self._meta())

    def joint_policy(self):
        """The joint policy an export would load, in memory (None where not exportable)."""
        if not self.exportable:
            return None
        return joint_policy(self.sharing, [m.policy for m in self.models], self.config, self._meta())

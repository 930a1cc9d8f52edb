"""The main job's settings: the presets of ``presets.yaml`` with the flags applied, checked."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources

import yaml

from wildfire.checks import MAX_TIMESTEPS, check_episodes, check_int

from .backends import check_backend_args
from .jobs import TRAIN_ORDER, JobError


def load_presets() -> dict[str, dict]:
    """The presets of ``presets.yaml``."""
    text = (resources.files("wildfire_spoa") / "presets.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text)


PAIRINGS = ("single", "pooled")
DEFAULT_EVAL_WORKERS = 2  # one per core of a 2-core machine


def agent_steps(p: Mapping, n_agents: int) -> int:
    """A run's training length in agent-steps: ``timesteps`` as given, or the preset's
    ``game_steps`` (RLlib's and so the paper's count: environment steps) times the agents."""
    return int(p["game_steps"]) * n_agents if "game_steps" in p else int(p["timesteps"])


@dataclass(frozen=True)
class Settings:
    """A main job's settings: its preset with the flags applied, checked (``resolve_settings``);
    the fields are ``presets.yaml``'s keys."""

    preset: str
    blocks: dict[str, str]  # the hyperparameter block per setting
    timesteps: int | None  # agent-steps per run, or
    game_steps: int | None  # game-steps per run, times the scenario's agents
    episodes: int
    seeds: tuple[int, ...]
    mmdp_seeds: tuple[int, ...]  # the MMDP side's seeds (the optimum needs fewer teams): seeds unless told
    pairing: str
    behaviour_episodes: int
    save_freq: int
    nashgap_share: float
    nashgap_params: tuple[str, ...]
    nashgap_episodes: int
    control: bool  # train the w = 1 control of each scenario's MG side (evaluation.poa.decomposition)
    train_args: tuple[str, ...]
    overrides: tuple[str, ...]  # -params of every training run

    def seeds_of(self, setting: str) -> tuple[int, ...]:
        """The training seeds of ``setting``."""
        return self.mmdp_seeds if setting == "mmdp" else self.seeds

    def agent_steps(self, n_agents: int) -> int:
        """A run's training length in agent-steps for a game of ``n_agents``."""
        if self.game_steps is not None:
            return self.game_steps * n_agents
        return int(self.timesteps)

    def length(self) -> str:
        """The training length in words."""
        if self.game_steps is not None:
            return f"{self.game_steps} game-steps (x agents = agent-steps)"
        return f"{self.timesteps} agent-steps"


def resolve_settings(args: argparse.Namespace, presets: dict[str, dict]) -> Settings:
    """The preset with the flags applied, validated."""
    p = dict(presets[args.preset])
    for key in (
        "timesteps",
        "episodes",
        "seeds",
        "mmdp_seeds",
        "behaviour_episodes",
        "save_freq",
        "block",
        "pairing",
        "nashgap_share",
        "nashgap_params",
        "nashgap_episodes",
        "control",
    ):
        v = getattr(args, key, None)
        if v is not None:
            p[key] = v
    if args.timesteps is not None:
        p.pop("game_steps", None)  # --timesteps counts agent-steps and wins over the preset's unit
    for key in ("timesteps", "game_steps"):
        if key in p:
            check_int(f"--{key.replace('_', '-')}", p[key], 1, MAX_TIMESTEPS, error=JobError)
    if "save_freq" in p:
        check_int("--save-freq", p["save_freq"], 1, error=JobError)
    check_episodes("--episodes", p["episodes"], error=JobError)
    p.setdefault("nashgap_share", 0)
    p.setdefault("nashgap_episodes", p["episodes"])  # a preset without its own: its Monte Carlo episodes
    share = p["nashgap_share"]
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 <= share <= 1:
        raise JobError(
            f"--nashgap-share = {share!r} is invalid: a number in [0, 1], a share of each agent's own "
            "training (0: no Nash gap)"
        )
    check_episodes("--nashgap-episodes", p["nashgap_episodes"], error=JobError)
    check_int("--behaviour-episodes", p["behaviour_episodes"], 0, error=JobError)
    p.setdefault("mmdp_seeds", p["seeds"])
    for key in ("seeds", "mmdp_seeds"):
        if not p[key] or any(s < 0 for s in p[key]) or len(set(p[key])) != len(p[key]):
            raise JobError(f"--{key.replace('_', '-')} = {p[key]} is invalid: distinct integers >= 0")
    for key in ("jobs", "eval_workers"):
        check_int(f"--{key.replace('_', '-')}", getattr(args, key), 1, error=JobError)
    from agents.hyperparams import block_names

    p["block"] = setting_blocks(p["block"])
    for setting, block in p["block"].items():
        if block not in block_names():
            which = "" if len(set(p["block"].values())) == 1 else f" (the {setting} runs')"
            raise JobError(f"--block = {block!r}{which} is invalid: one of {block_names()}")
    check_backend_args(args)
    return Settings(
        preset=args.preset,
        blocks=p["block"],
        timesteps=int(p["timesteps"]) if "timesteps" in p else None,
        game_steps=int(p["game_steps"]) if "game_steps" in p else None,
        episodes=int(p["episodes"]),
        seeds=tuple(int(x) for x in p["seeds"]),
        mmdp_seeds=tuple(int(x) for x in p["mmdp_seeds"]),
        pairing=str(p["pairing"]),
        behaviour_episodes=int(p["behaviour_episodes"]),
        save_freq=int(p["save_freq"]),
        nashgap_share=float(p["nashgap_share"]),
        nashgap_params=tuple(p.get("nashgap_params") or ()),
        nashgap_episodes=int(p["nashgap_episodes"]),
        control=bool(p.get("control", False)),
        train_args=tuple(p.get("train_args") or ()),
        overrides=tuple(args.hyperparams),
    )


def setting_blocks(block: str | dict) -> dict[str, str]:
    """The preset's ``block`` per setting: one name for both, or a mapping ``{mg: ..., mmdp: ...}``."""
    if isinstance(block, str):
        return {s: block for s in TRAIN_ORDER}
    if not isinstance(block, dict) or sorted(block) != sorted(TRAIN_ORDER):
        raise JobError(
            f"block = {block!r} is invalid: a block name, or one per setting {{mg: ..., mmdp: ...}}"
        )
    return {s: str(block[s]) for s in TRAIN_ORDER}

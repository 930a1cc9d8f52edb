"""The main job's settings: the presets of ``presets.yaml`` with the flags applied, checked."""

from __future__ import annotations

import argparse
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


def agent_steps(p: dict, n_agents: int) -> int:
    """A run's training length in agent-steps: ``timesteps`` as given, or the preset's
    ``game_steps`` (RLlib's and so the paper's count: environment steps) times the agents."""
    return int(p["game_steps"]) * n_agents if "game_steps" in p else int(p["timesteps"])


def resolve_settings(args: argparse.Namespace, presets: dict[str, dict]) -> dict:
    """The preset with the flags applied, validated."""
    p = dict(presets[args.preset])
    for key in (
        "timesteps",
        "episodes",
        "seeds",
        "behaviour_episodes",
        "save_freq",
        "block",
        "pairing",
        "nashgap_share",
        "nashgap_params",
        "nashgap_episodes",
    ):
        v = getattr(args, key)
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
    p.setdefault("nashgap_episodes", 2)
    share = p["nashgap_share"]
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 <= share <= 1:
        raise JobError(
            f"--nashgap-share = {share!r} is invalid: a number in [0, 1], a share of each agent's own "
            "training (0: no Nash gap)"
        )
    check_episodes("--nashgap-episodes", p["nashgap_episodes"], error=JobError)
    check_int("--behaviour-episodes", p["behaviour_episodes"], 0, error=JobError)
    if any(s < 0 for s in p["seeds"]) or len(set(p["seeds"])) != len(p["seeds"]):
        raise JobError(f"--seeds = {p['seeds']} is invalid: distinct integers >= 0")
    for key in ("jobs", "eval_workers"):
        check_int(f"--{key.replace('_', '-')}", getattr(args, key), 1, error=JobError)
    from agents.hyperparams import block_names

    p["block"] = setting_blocks(p["block"])
    for setting, block in p["block"].items():
        if block not in block_names():
            which = "" if len(set(p["block"].values())) == 1 else f" (the {setting} runs')"
            raise JobError(f"--block = {block!r}{which} is invalid: one of {block_names()}")
    check_backend_args(args)
    p["overrides"] = list(args.hyperparams)
    return p


def setting_blocks(block: str | dict) -> dict[str, str]:
    """The preset's ``block`` per setting: one name for both, or a mapping ``{mg: ..., mmdp: ...}``."""
    if isinstance(block, str):
        return {s: block for s in TRAIN_ORDER}
    if not isinstance(block, dict) or sorted(block) != sorted(TRAIN_ORDER):
        raise JobError(
            f"block = {block!r} is invalid: a block name, or one per setting {{mg: ..., mmdp: ...}}"
        )
    return {s: str(block[s]) for s in TRAIN_ORDER}

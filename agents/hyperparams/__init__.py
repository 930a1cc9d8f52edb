"""Zoo-style YAML hyperparameters: blocks, presets, ``key:value`` overrides, resolved to SB3 kwargs."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml

from wildfire.checks import MAX_TIMESTEPS, check_int
from wildfire.files import read_yaml

from .errors import HyperparamError

DEFAULT_FILE = Path(__file__).parent / "ppo.yml"
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU"}  # name -> torch.nn class (torch loads only to train)
EXTRA_KEYS = ("n_timesteps", "n_envs", "policy", "warm_start")
POLICIES = ("MlpPolicy", "OneHotMlpPolicy", "TorusCnnPolicy")
HIDDEN_DTYPES = ("float32", "bfloat16")  # OneHotMlpPolicy's hidden_dtype (agents.kernels.bf16_layers)


def load_blocks(path: str | Path = DEFAULT_FILE) -> dict[str, dict]:
    """All blocks of a YAML hyperparameter file."""
    path = Path(path)
    if not path.exists():
        raise HyperparamError(f"--conf-file = {str(path)!r} is invalid: no such file")
    try:
        blocks = read_yaml(path) or {}
    except (OSError, ValueError) as e:
        raise HyperparamError(f"--conf-file = {str(path)!r} is invalid: {e}") from None
    if not isinstance(blocks, dict) or "default" not in blocks:
        raise HyperparamError(f"{path}: needs a mapping with a 'default' block")
    return blocks


class _OverrideLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading a number in exponent form without a dot (``3e-5``) as a float,
    as YAML 1.2 and a command line do; YAML 1.1 makes it a string, at any depth of a value."""


_OverrideLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"), list("-+0123456789.")
)


def parse_override(item: str) -> tuple[str, Any]:
    """``key:value`` with the value read as YAML (``learning_rate:1e-3``,
    ``policy_kwargs:{net_arch: [64]}``, ``policy_kwargs.net_arch:[64]``); a number written as
    ``3e-5`` is a number, here and inside a mapping or list (``_OverrideLoader``)."""
    if ":" not in item:
        raise HyperparamError(f"-params {item!r} is invalid: expected key:value")
    key, _, raw = item.partition(":")
    if not key:
        raise HyperparamError(f"-params {item!r} is invalid: empty key")
    try:
        value = yaml.load(raw, Loader=_OverrideLoader)  # a SafeLoader: no objects built
    except yaml.YAMLError as e:
        raise HyperparamError(f"-params {item!r}: value {raw!r} is not valid YAML ({e})") from None
    return key, value


def block_names(path: str | Path = DEFAULT_FILE) -> list[str]:
    """The blocks ``--block`` can name (not the per-scenario ``<scenario>/<setting>`` ones)."""
    return sorted(k for k in load_blocks(path) if "/" not in k)


def resolve(
    scenario: str,
    setting: str,
    block: str | None = "default",
    overrides: list[str] | None = None,
    path: str | Path = DEFAULT_FILE,
) -> dict[str, Any]:
    """default <- ``<scenario>/<setting>`` block <- ``block`` <- overrides (plain, JSON-able)."""
    blocks = load_blocks(path)
    hp = copy.deepcopy(blocks["default"])
    key = f"{scenario}/{setting}"
    if key in blocks:
        hp.update(copy.deepcopy(blocks[key]))
    if block is not None and block != "default":
        if block not in blocks or "/" in block:
            raise HyperparamError(f"--block = {block!r} is invalid: one of {block_names(path)} in {path}")
        hp.update(copy.deepcopy(blocks[block]))
    for item in overrides or []:
        k, v = parse_override(item)
        set_dotted(hp, k, v)
    return hp


def get_dotted(hp: dict[str, Any], key: str) -> Any:
    """``hp[key]``, a dotted key reading one entry of a nested block; None where absent."""
    node: Any = hp
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def set_dotted(hp: dict[str, Any], key: str, value: Any) -> None:
    """``hp[key] = value``; a dotted key sets one entry of a nested block and keeps its others
    (``policy_kwargs.hidden_dtype:bfloat16``)."""
    *path, last = key.split(".")
    node = hp
    for i, part in enumerate(path):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif not isinstance(child, dict):
            where = ".".join(path[: i + 1])
            raise HyperparamError(f"-params {key}: {where} is {child!r}, not a mapping")
        node = child
    if not last:
        raise HyperparamError(f"-params {key!r} is invalid: empty key")
    node[last] = value


SCHEDULED_KEYS = ("learning_rate", "clip_range")


def parse_schedule(key: str, value: Any):
    """``lin_<x>`` (rl-zoo's notation): from x at the start of the run down to 0 at its end, as
    SB3 schedules do over ``progress_remaining`` (a resumed run continues the same line)."""
    from stable_baselines3.common.utils import LinearSchedule

    if isinstance(value, str) and value.startswith("lin_"):
        try:
            start = float(value[4:])
        except ValueError:
            start = -1.0
        if start > 0:
            return LinearSchedule(start, 0.0, 1.0)
    raise HyperparamError(f"{key} = {value!r} is invalid: a number > 0 or 'lin_<number>' (linear decay to 0)")


PPO_ONLY_KEYS = ("clip_range", "clip_range_vf", "ent_coef", "vf_coef", "n_epochs", "max_grad_norm")


def check_known_keys(hp: dict[str, Any], algo_cls: type) -> None:
    """Refuse a hyperparameter that is neither one of ours nor an argument of ``algo_cls`` (a
    typo such as ``n_epochz`` would otherwise be dropped or fail inside SB3)."""
    import inspect

    accepted = set(inspect.signature(algo_cls.__init__).parameters)
    for k in hp:
        if k not in EXTRA_KEYS and k not in accepted and k not in PPO_ONLY_KEYS:
            raise HyperparamError(f"hyperparameter {k!r} is not an argument of {algo_cls.__name__}")


def sb3_kwargs(hp: dict[str, Any], algo_cls: type, n_slots: int) -> dict[str, Any]:
    """Keyword arguments for ``algo_cls`` from resolved hyperparameters: drops our extra keys and
    those the algorithm does not take, turns ``batch_size: full`` and activation names into values."""
    import inspect

    check_known_keys(hp, algo_cls)
    accepted = set(inspect.signature(algo_cls.__init__).parameters)
    out: dict[str, Any] = {}
    for k, v in hp.items():
        if k in EXTRA_KEYS or k not in accepted:
            continue  # our own keys, and PPO-specific ones dropped for e.g. TRPO (check_known_keys)
        if v is None and algo_cls.__name__ == "TRPO":
            continue  # e.g. target_kl: TRPO's trust-region size must be a number; keep its default
        out[k] = copy.deepcopy(v)
    for k in SCHEDULED_KEYS:
        if isinstance(out.get(k), str):
            out[k] = parse_schedule(k, out[k])
    if out.get("batch_size") == "full":
        out["batch_size"] = int(hp["n_steps"]) * n_slots
    pk = out.get("policy_kwargs") or {}
    act = pk.get("activation_fn", "tanh")
    if isinstance(act, str):
        if act not in ACTIVATIONS:
            raise HyperparamError(
                f"policy_kwargs.activation_fn = {act!r} is invalid: one of {sorted(ACTIVATIONS)}"
            )
        from torch import nn

        pk["activation_fn"] = getattr(nn, ACTIVATIONS[act])
    out["policy_kwargs"] = pk
    return out


def validate(hp: dict[str, Any]) -> None:
    """Check the values that would otherwise fail deep inside SB3."""
    from .warm_start import check_warm_start

    check_warm_start(hp.get("warm_start"))
    check_int("n_timesteps", hp.get("n_timesteps"), 1, MAX_TIMESTEPS, error=HyperparamError)
    for k in ("n_envs", "n_steps"):
        check_int(k, hp.get(k), 1, error=HyperparamError)
    b = hp.get("batch_size")
    if b != "full" and (not isinstance(b, int) or b < 2):
        raise HyperparamError(f"batch_size = {b!r} is invalid: an integer >= 2 or 'full'")
    for k in SCHEDULED_KEYS:
        if isinstance(hp.get(k), str):
            parse_schedule(k, hp[k])
    for k in ("learning_rate", "gamma", "gae_lambda"):
        v = hp.get(k)
        if k in SCHEDULED_KEYS and isinstance(v, str):
            continue
        if not isinstance(v, (int, float)) or isinstance(v, bool) or v <= 0:
            raise HyperparamError(f"{k} = {v!r} is invalid: a number > 0")
    pk = hp.get("policy_kwargs") or {}
    arch = pk.get("net_arch", [256, 256])
    if not isinstance(arch, list) or not all(isinstance(x, int) and x > 0 for x in arch):
        raise HyperparamError(f"policy_kwargs.net_arch = {arch!r} is invalid: a list of positive integers")
    if hp.get("policy") not in POLICIES:
        raise HyperparamError(f"policy = {hp.get('policy')!r} is invalid: one of {list(POLICIES)}")
    if "hidden_dtype" in pk:
        if pk["hidden_dtype"] not in HIDDEN_DTYPES:
            raise HyperparamError(
                f"policy_kwargs.hidden_dtype = {pk['hidden_dtype']!r} is invalid: one of {list(HIDDEN_DTYPES)}"
            )
        if hp.get("policy") != "OneHotMlpPolicy":
            raise HyperparamError(
                f"policy_kwargs.hidden_dtype is invalid with policy {hp.get('policy')!r}: only "
                "OneHotMlpPolicy takes it"
            )

"""What ``--policy`` can name: a trained run folder (weights-only files) or a baseline by name."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.inference.baselines import BASELINES, make_baseline
from agents.inference.policy_format import load_policy, read_policy_meta
from agents.run_folder import CONFIG, GAME, POLICY_META, POLICY_WEIGHTS
from wildfire import GameConfig, config_from_dict
from wildfire.files import file_sha256, read_json
from wildfire.scenario_identity import game_differences, resolve_scenario

BASELINE_NAMES = ("still", "random", "greedy")


def weights_sha256(run: Path) -> str:
    """SHA-256 of a run folder's ``policy.safetensors``: which weights an evaluation was made of."""
    return file_sha256(Path(run) / POLICY_WEIGHTS)


LOCATION_KEYS = ("name", "path")  # where a run's folder lay when it was evaluated, not which policy it is


def policy_identity(info: dict[str, Any]) -> dict[str, Any]:
    """What names a policy in an evaluation's record however its runs folder is moved: a run by its
    weights, kind and setting; anything else by its whole record."""
    if info.get("type") == "run" and info.get("weights_sha256"):
        return {k: v for k, v in info.items() if k not in LOCATION_KEYS}
    return info


def recorded_run(info: dict[str, Any], eval_folder: str | Path) -> Path:
    """The run folder of an evaluation's policy record: its recorded path or, once the runs folder has
    been moved, the nearest folder above the evaluation that holds the same weights."""
    recorded = Path(info["path"]) if info.get("path") else None
    want = info.get("weights_sha256")
    for folder in ([recorded] if recorded else []) + list(Path(eval_folder).resolve().parents):
        try:
            found = weights_sha256(folder)
        except FileNotFoundError:  # not a run folder
            continue
        if want in (None, found):
            return folder
    raise FileNotFoundError(
        f"{eval_folder}: its run folder {recorded} is not there (or holds other weights now), and no folder "
        "above the evaluation holds the weights it was made of"
    )


def run_config(folder: Path) -> GameConfig:
    """The game a run was trained on, from its ``game.json``."""
    gj = folder / GAME
    if not gj.exists():
        raise FileNotFoundError(f"{folder} is not a run folder: it has no {GAME}")
    return config_from_dict(read_json(gj))


def check_exportable(folder: Path) -> None:
    """Refuse a run whose algorithm exports no weights-only policy (``recurrent_ppo``: an LSTM
    policy, which ``policy.json`` + ``policy.safetensors`` cannot hold), saying so."""
    conf = folder / CONFIG
    if (folder / POLICY_META).exists() or not conf.is_file():
        return
    try:
        algo = read_json(conf).get("algo")
    except (OSError, ValueError, AttributeError):
        return  # not a run of agents.train: the file checks say what is missing
    if algo == "recurrent_ppo":
        raise ValueError(
            f"{folder} is a recurrent_ppo run: its LSTM policy has no weights-only form ({POLICY_META} + "
            f"{POLICY_WEIGHTS}, what evaluation reads), so it cannot be evaluated; its SB3 model is model.zip"
        )


def check_policy_spec(
    spec: str, scenario: str | None, scenario_name: str | None = None
) -> tuple[GameConfig, dict[str, Any]]:
    """Validate ``spec`` before any work: the game config and a description of the policy.
    ``scenario`` is a name or a .yaml file (``resolve_scenario``), whose game a run must have been
    trained on; ``scenario_name`` the game's name when only that is known."""
    asked = None if scenario is None else resolve_scenario(scenario)
    scenario_name = scenario_name or (None if asked is None else asked.name)
    if spec in BASELINE_NAMES or spec in BASELINES:
        if asked is None:
            raise ValueError(f"policy = {spec!r} is a baseline: --scenario is required")
        if spec not in BASELINES:
            raise ValueError(f"policy = {spec!r} is not available; baselines: {sorted(BASELINES)}")
        return asked, {"type": "baseline", "name": spec, "setting": "baseline"}
    folder = Path(spec)
    if not folder.is_dir():
        raise FileNotFoundError(
            f"policy = {spec!r} is neither a baseline ({', '.join(sorted(BASELINES))}) nor a run folder"
        )
    check_exportable(folder)
    for f in (POLICY_META, POLICY_WEIGHTS, GAME):
        if not (folder / f).exists():
            raise FileNotFoundError(f"{folder} is not a run folder: it has no {f}")
    meta = read_policy_meta(folder)
    cfg = run_config(folder)
    if scenario_name is not None and cfg.name != scenario_name:
        raise ValueError(f"{folder} was trained on scenario {cfg.name!r}, not {scenario_name!r}")
    if asked is not None and (diff := game_differences(cfg, asked)):
        raise ValueError(
            f"{folder} was trained on another game than {scenario} gives (the run's -> the asked: {'; '.join(diff)})"
        )
    info = {
        "type": "run",
        "name": str(folder),
        "path": str(folder.resolve()),
        "setting": cfg.setting,
        "kind": meta.get("kind"),
        "weights_sha256": weights_sha256(folder),
    }
    return cfg, info


def build_policy(spec: str, cfg: GameConfig) -> object:
    """The joint policy object for a spec already checked by ``check_policy_spec``."""
    if spec in BASELINES:
        return make_baseline(spec, cfg)
    return load_policy(spec)

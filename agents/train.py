"""``python -m agents.train``: train wildfire learners with SB3 (rl-zoo-like flags), write a run folder.

Example: ``python -m agents.train --scenario scenario1 --setting mmdp --block quick -P``.
``-n`` counts agent-steps (games x agents x steps), for every reduction.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wildfire.checks import MAX_TIMESTEPS, check_int
from wildfire.files import check_writable, read_json

from .help_format import DefaultsHelpFormatter
from .hyperparams import (
    DEFAULT_FILE,
    HyperparamError,
    block_names,
    get_dotted,
    load_blocks,
    parse_override,
    resolve,
    validate,
)
from .learners.algos import ALGOS, DEFAULT_SHARING, VEC_ENVS, AlgoError, check_combination, check_policy
from .run_folder import (
    CHECKPOINT_STATE,
    CONFIG,
    GAME,
    PROGRESS,
    SUMMARY,
    TENSORBOARD,
    RunFolderError,
    last_checkpoint,
    prepare,
    run_dir,
    save_checkpoint,
    training_lock,
    training_sessions,
    write_json,
)

if TYPE_CHECKING:
    from wildfire import GameConfig


class CLIError(ValueError):
    """A command-line value is invalid."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="agents.train",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    p.add_argument(
        "--scenario", default="scenario1", help="scenario name (wildfire-spoa scenarios) or .yaml file"
    )
    p.add_argument("--setting", default="mmdp", help="mg | mmdp")
    p.add_argument(
        "--sharing", default=None, help="shared | separate | central (none: separate for mg, shared for mmdp)"
    )
    p.add_argument(
        "--algo", default="ppo", help=f"one of {', '.join(ALGOS)} (recurrent_ppo runs export no policy.json)"
    )
    p.add_argument(
        "--vec-env",
        default="fast",
        help="fast | supersuit (SuperSuit over the PettingZoo env; --sharing shared)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="training seed (learner i of a separate run: seed * 1000 + i)",
    )
    p.add_argument(
        "-n",
        "--n-timesteps",
        type=int,
        default=None,
        help="agent-steps to train; training stops at the first whole rollout past it (none: from the block)",
    )
    p.add_argument("--conf-file", default=str(DEFAULT_FILE), help="YAML hyperparameter file")
    p.add_argument(
        "--block",
        default="default",
        help=f"hyperparameter block of --conf-file on top of 'default' (the paper's Table 2); the shipped "
        f"file has {', '.join(block_names())}",
    )
    p.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="overrides of single values, read as YAML; a dotted key sets one entry of a nested one",
    )
    p.add_argument("--n-envs", type=int, default=None, help="parallel games (none: from the block)")
    p.add_argument(
        "--save-freq",
        type=int,
        default=100_000,
        help="checkpoint every this many agent-steps, at the next rollout's start (0: at the end only)",
    )
    p.add_argument(
        "--eval-freq",
        type=int,
        default=0,
        help="evaluate over 64 games every this many agent-steps (0: never)",
    )
    p.add_argument("-tb", "--tensorboard-log", default=None, help="TensorBoard folder (none: <run>/tb)")
    p.add_argument(
        "-f", "--log-folder", "--runs", dest="log_folder", default="runs", help="root of the run folders"
    )
    p.add_argument("--device", default="cpu", help="cpu | cuda | auto")
    p.add_argument("--threads", type=int, default=1, help="torch and BLAS threads (1 is fastest on 2 cores)")
    p.add_argument("-P", "--progress", action="store_true", help="show a progress bar")
    p.add_argument("--resume", action="store_true", help="continue the run from its last checkpoint")
    p.add_argument(
        "--force", action="store_true", help="replace an existing run (removed once the new one can start)"
    )
    p.add_argument("-v", "--verbose", type=int, default=0)
    return p


def rollout_agent_steps(hp: dict[str, Any], n_agents: int) -> int:
    """Agent-steps of one rollout (every reduction collects n_envs games x n_steps x N agents)."""
    return int(hp["n_envs"]) * int(hp["n_steps"]) * n_agents


def plan(args: argparse.Namespace) -> dict[str, Any]:
    """Validate every flag and resolve the run; raises with a clear message before any training."""
    sharing = _check_flags(args)
    cfg = _load_config(args)
    hp = resolve(cfg.name, args.setting, args.block, args.hyperparams, args.conf_file)
    if not args.resume:
        check_block_warm_start(args, hp)
    folder = run_dir(
        args.log_folder,
        cfg.name,
        args.setting,
        sharing,
        args.algo,
        args.seed,
        vec_env=args.vec_env,
        policy=hp["policy"],
    )
    done = 0
    if args.resume:
        hp, done = _resumed_hyperparams(args, folder)
    _apply_budget(args, hp, done)
    validate(hp)
    check_policy(args.algo, sharing, hp["policy"])
    _check_rollout(hp, cfg.n_agents)
    _check_folders(args)
    return {"config": cfg, "hp": hp, "sharing": sharing, "folder": folder}


def _check_flags(args: argparse.Namespace) -> str:
    """Refuse an invalid flag or combination of flags; returns the sharing."""
    if args.setting not in DEFAULT_SHARING:
        raise CLIError(f"--setting = {args.setting!r} is invalid: 'mg' or 'mmdp'")
    if args.resume and args.force:
        raise CLIError("--resume and --force contradict each other: resume keeps the run, force replaces it")
    sharing = args.sharing or DEFAULT_SHARING[args.setting]
    check_combination(args.algo, sharing, args.setting)
    if args.vec_env not in VEC_ENVS:
        raise CLIError(f"--vec-env = {args.vec_env!r} is invalid: one of {list(VEC_ENVS)}")
    if args.vec_env == "supersuit" and (sharing != "shared" or args.algo == "maskable_ppo"):
        raise CLIError(
            "--vec-env supersuit is invalid here: it serves --sharing shared with ppo, trpo or recurrent_ppo"
        )
    _check_numbers(args)
    _check_device(args.device)
    return sharing


def _check_numbers(args: argparse.Namespace) -> None:
    """The integer flags are in range."""
    for flag, v, lo in (
        ("--seed", args.seed, 0),
        ("--save-freq", args.save_freq, 0),
        ("--eval-freq", args.eval_freq, 0),
        ("--threads", args.threads, 1),
    ):
        check_int(flag, v, lo, error=CLIError)
    if args.n_timesteps is not None:
        check_int("--n-timesteps", args.n_timesteps, 1, MAX_TIMESTEPS, error=CLIError)
    if args.n_envs is not None:
        check_int("--n-envs", args.n_envs, 1, error=CLIError)


def _check_device(device: str) -> None:
    """``--device`` is known, and CUDA is there when asked for."""
    if device not in ("cpu", "cuda", "auto"):
        raise CLIError(f"--device = {device!r} is invalid: 'cpu', 'cuda' or 'auto'")
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise CLIError("--device = 'cuda' is invalid here: no CUDA device is available")


def _load_config(args: argparse.Namespace) -> GameConfig:
    """The game of ``--scenario`` and ``--setting``; a scenario error is a ``CLIError`` naming the flag."""
    from wildfire import ConfigError, load_scenario

    try:
        return load_scenario(args.scenario, setting=args.setting)
    except ConfigError as e:
        msg = str(e)
        raise CLIError(
            "--" + msg if msg.startswith("scenario = ") else f"--scenario {args.scenario}: {msg}"
        ) from None


def _resumed_hyperparams(args: argparse.Namespace, folder: Path) -> tuple[dict[str, Any], int]:
    """The saved hyperparameters of the run to resume and its agent-steps so far; refuses flags that
    contradict them."""
    ck = last_checkpoint(folder)
    if ck is None or not (folder / CONFIG).exists():
        raise CLIError(f"--resume: {folder} has no checkpoint to resume from")
    try:
        saved = read_json(folder / CONFIG)
    except (OSError, ValueError) as e:
        raise CLIError(f"--resume: {e}") from None
    if saved.get("block", args.block) != args.block:
        raise CLIError(
            f"--block {args.block} contradicts the run's block {saved['block']}: a resumed run keeps it"
        )
    for item in args.hyperparams:
        key, value = parse_override(item)
        if get_dotted(saved["hyperparams"], key) != value:
            raise CLIError(
                f"-params {item} contradicts the resumed run's {key} = "
                f"{get_dotted(saved['hyperparams'], key)!r}: a resumed run keeps its hyperparameters"
            )
    hp = saved["hyperparams"]
    done = int(json.loads((ck / CHECKPOINT_STATE).read_text())["agent_steps"])
    if args.n_envs is not None and args.n_envs != hp["n_envs"]:
        raise CLIError(
            f"--n-envs = {args.n_envs} contradicts the run's {hp['n_envs']} games: a resumed run keeps them"
        )
    return hp, done


def _apply_budget(args: argparse.Namespace, hp: dict[str, Any], done: int) -> None:
    """Set ``-n`` and ``--n-envs`` in ``hp``; ``-n`` may not undercut the ``done`` agent-steps."""
    if args.n_timesteps is not None:
        if args.n_timesteps < done:
            raise CLIError(
                f"--n-timesteps = {args.n_timesteps} is invalid with --resume: the run has {done} agent-steps "
                "already; give at least that many"
            )
        hp["n_timesteps"] = args.n_timesteps
    if args.n_envs is not None:
        hp["n_envs"] = args.n_envs


def _check_rollout(hp: dict[str, Any], n_agents: int) -> None:
    """The budget holds at least one rollout."""
    rollout = rollout_agent_steps(hp, n_agents)
    if hp["n_timesteps"] < rollout:
        raise CLIError(
            f"--n-timesteps = {hp['n_timesteps']} is invalid: less than one rollout ({rollout} agent-steps = "
            f"n_envs {hp['n_envs']} x n_steps {hp['n_steps']} x {n_agents} agents); give at least {rollout} "
            "or smaller n_envs / n_steps"
        )


def _check_folders(args: argparse.Namespace) -> None:
    """The log and TensorBoard folders can be written (they are made once training starts)."""
    try:
        check_writable(args.log_folder, "--log-folder", create=False)
        if args.tensorboard_log:
            check_writable(args.tensorboard_log, "--tensorboard-log", create=False)
    except ValueError as e:
        raise CLIError(str(e)) from None


def check_block_warm_start(args: argparse.Namespace, hp: dict[str, Any]) -> None:
    """Refuse a ``--block`` whose warm start does not apply to ``--setting`` (the ``warm`` block
    with ``--setting mg``): the run would quietly train from scratch under the block's name. A
    ``-params warm_start...`` override says what it wants, so it is taken as it is."""
    from .hyperparams.warm_start import applies

    if any(item.split(":", 1)[0].split(".")[0] == "warm_start" for item in args.hyperparams or []):
        return
    block_ws = load_blocks(args.conf_file).get(args.block, {}).get("warm_start")
    ws = hp.get("warm_start")
    if block_ws and ws and not applies(ws, args.setting):
        settings = ", ".join(ws.get("settings") or []) or "no setting"
        raise CLIError(
            f"--block {args.block} is invalid with --setting {args.setting}: its warm start (behaviour cloning "
            f"of the {ws.get('expert')} expert) applies to {settings} only, since on the MG side a warm start "
            "can bias which equilibrium is found; give an MG run a block without one (quick or long), or warm-mg"
        )


def build_trainer(args: argparse.Namespace, p: dict[str, Any]):
    """The trainer of the run; a block or override SB3 or the policy refuses is a ``CLIError``."""
    from .learners import make_trainer

    tb = args.tensorboard_log or str(p["folder"] / TENSORBOARD)
    try:
        return make_trainer(
            p["config"],
            p["hp"],
            p["sharing"],
            args.algo,
            args.seed,
            args.device,
            tb,
            args.verbose,
            vec_env=args.vec_env,
        )
    except (TypeError, ValueError) as e:
        raise CLIError(
            f"the hyperparameters (--block {args.block} and -params) are invalid for SB3: {e}"
        ) from None


def run(args: argparse.Namespace) -> Path:
    """Validate, build the learners, prepare the folder, train (resuming if asked), save and
    export; returns the run folder. Nothing on disk changes before the learners are built, and
    nothing in the run folder while another process trains it (``training_lock``)."""
    from .kernels.threads import limit_threads

    p = plan(args)
    limit_threads(args.threads)  # after plan, which checks --threads
    cfg, hp, sharing, folder = p["config"], p["hp"], p["sharing"], p["folder"]
    trainer = build_trainer(args, p)
    with training_lock(folder):
        return _train(args, trainer, cfg, hp, sharing, folder)


def _train(args: argparse.Namespace, trainer, cfg, hp: dict, sharing: str, folder: Path) -> Path:
    """``run``'s writing part, with the run folder held (``training_lock``)."""
    import numpy as np
    import stable_baselines3
    import torch

    from wildfire.provenance import provenance

    from .hyperparams.warm_start import applies
    from .kernels.bf16_layers import effective_hidden_dtype

    prepare(folder, args.resume, args.force)
    resolved = {
        "scenario": cfg.name,
        "scenario_source": str(args.scenario),
        "setting": args.setting,
        "sharing": sharing,
        "algo": args.algo,
        "vec_env": args.vec_env,
        "seed": args.seed,
        "device": args.device,
        "threads": args.threads,
        "block": args.block,
        "hyperparams": hp,
        # the arithmetic this CPU gave the run (a bfloat16 request stays float32 without native products)
        "hidden_dtype": getattr(trainer, "hidden_dtype", None)
        or effective_hidden_dtype((hp.get("policy_kwargs") or {}).get("hidden_dtype")),
        "learner": type(trainer).__name__,  # how the reduction was computed (same mathematics)
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "numpy": np.__version__,
        },
        "provenance": provenance(),
    }
    if args.resume:
        ck = last_checkpoint(folder)
        trainer.resume(ck, device=args.device)
        (folder / SUMMARY).unlink(missing_ok=True)  # written last: unfinished until this session ends
        print(f"resuming {folder} from {ck.name} ({trainer.agent_steps} agent-steps)", file=sys.stderr)
    # read before config.json is rewritten: it holds the sessions before this one
    resolved["sessions"] = training_sessions(folder, args.resume, resolved["provenance"], trainer.agent_steps)
    write_json(folder / GAME, cfg.to_dict())
    write_json(folder / CONFIG, resolved)
    t0 = time.time()
    if not args.resume and applies(hp.get("warm_start"), args.setting):
        _warm_start(trainer, hp, folder, args.seed)
    callbacks = _callbacks(args, trainer, folder, cfg, int(hp["n_timesteps"]))
    episodes0 = trainer.stats.n_episodes
    trainer.learn(hp["n_timesteps"], callbacks)
    minutes = (time.time() - t0) / 60
    save_checkpoint(folder, trainer, {"final": True, "stats": trainer.stats.state_dict()})
    trainer.save(folder)
    trainer.save_sb3_zips(folder)
    trainer.export(folder)
    s = trainer.stats
    summary = {
        "agent_steps": trainer.agent_steps,
        "train_minutes_this_session": round(minutes, 3),
        "episodes_this_session": s.n_episodes - episodes0,
        "episodes": s.n_episodes,
        "healthy_fraction_last100": float(np.mean(s.healthy)) if s.healthy else None,
        "return_last100": [float(np.mean(q)) if q else None for q in s.returns],
        "burnt_last100": float(np.mean(s.burnt)) if s.burnt else None,
    }
    pol = trainer.joint_policy()
    if pol is not None:
        from .learners.callbacks import evaluate_healthy

        summary["eval_64_games"] = evaluate_healthy(pol, cfg, 64, seed=12345)
    write_json(folder / SUMMARY, summary)
    write_json(folder / PROGRESS, {"agent_steps": int(trainer.agent_steps), "total": int(hp["n_timesteps"])})
    return folder


def _warm_start(trainer, hp: dict[str, Any], folder: Path, seed: int) -> None:
    """Behaviour cloning before the first PPO step (statistics in ``warm_start.json``), and a line."""
    from .learners.warm_start import warm_start_run

    last = warm_start_run(trainer, hp, folder, seed)[-1]
    print(
        f"warm start ({hp['warm_start']['expert']}): {last['samples']} samples, accuracy {last['accuracy']:.3f}, "
        f"clone's healthy fraction {last['healthy_fraction_64']:.3f} (64 games)",
        file=sys.stderr,
    )


def _callbacks(args, trainer, folder: Path, cfg, total: int) -> list:
    from .learners.callbacks import PeriodicCallback, ProgressBarCallback, evaluate_healthy

    cbs = []
    if args.progress:
        cbs.append(ProgressBarCallback(total, lambda: trainer.agent_steps, desc=folder.parent.name))

    def _progress(steps: int) -> None:
        write_json(folder / PROGRESS, {"agent_steps": int(trainer.agent_steps), "total": total})

    # a small progress file for whoever watches the run from outside (the main job's progress bars)
    cbs.append(PeriodicCallback(max(1, total // 200), lambda: trainer.agent_steps, _progress))
    if args.save_freq:
        cbs.append(
            PeriodicCallback(
                args.save_freq,
                lambda: trainer.agent_steps,
                lambda s: save_checkpoint(folder, trainer, {"stats": trainer.stats.state_dict()}),
                between_updates=True,
            )
        )
    if args.eval_freq:

        def _eval(steps: int) -> None:
            pol = trainer.joint_policy()
            if pol is None:
                return
            res = evaluate_healthy(pol, cfg, 64, seed=steps)
            for k, v in res.items():
                trainer.models[0].logger.record(f"eval/{k}", v)

        cbs.append(PeriodicCallback(args.eval_freq, lambda: trainer.agent_steps, _eval))
    return cbs


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (2 for invalid input)."""
    args = build_parser().parse_args(argv)
    try:
        folder = run(args)
    except (CLIError, HyperparamError, AlgoError, RunFolderError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
